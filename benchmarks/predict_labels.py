"""SA-PETS-filter's held-out prediction under the passive-training labellings (the numbers of
``table.md``): ``python results/identification/passive-labels/predict_labels.py ENV SEEDS``,
e.g. ``sa_envs/QuadX-GatesWind-E3-v0 0,1,2``. Runs the ``predict`` job of ``sa-compare`` (preset
``cpu``) with ``SAPETSAgent.train_passive``'s ``labels`` / ``symbols`` set per row."""

import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import functools  # noqa: E402

import torch  # noqa: E402

from baselines.compare.experiments import Job, predict  # noqa: E402
from baselines.compare.presets import PRESETS  # noqa: E402
from sa_agents.pets.agent import SAPETSAgent  # noqa: E402

MODES = (("segment", "segment"), ("online", "online"), ("segment", "online"))

if __name__ == "__main__":
    torch.set_num_threads(1)
    env = sys.argv[1]
    orig = SAPETSAgent.train_passive
    for seed in [int(s) for s in sys.argv[2].split(",")]:
        for labels, symbols in MODES:
            SAPETSAgent.train_passive = functools.partialmethod(
                orig, labels=labels, symbols=symbols
            )
            t0 = time.time()
            rows = predict(Job("predict", "SA-PETS-filter", env, seed), PRESETS["cpu"])
            r = {row["metric"]: row["value"] for row in rows}
            keys = ("nll", "mse", "mse_normalized", "test_nmi", "situations")
            scores = {k: round(r[k], 5) for k in keys}
            mode = f"labels={labels} symbols={symbols}"
            print(env, seed, mode, scores, f"{time.time() - t0:.0f}s", flush=True)
