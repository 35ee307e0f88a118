"""``sa-compare``: run a comparison, write JSON + a markdown table + figures, print the table.

    sa-compare navigate --env sa_envs/UGV-Terrain-D1-v0 --methods SA-PETS,PETS,Dubins \\
        --pairs 50 --preset cpu --out results/navigate
    sa-compare quadx --methods SA-PETS,PETS --preset cpu
    sa-compare detect --preset smoke
    sa-compare report --out results/navigate      # re-make table and figures from the JSON
    sa-compare list                               # methods and experiments

Every run is resumable: rerunning the same command with the same ``--out`` skips the jobs
(method x env x seed) already finished. ``--workers N`` runs jobs in N processes;
``--backend ray`` sends them to Ray instead (N at a time). The jobs of a seed share one
passive training dataset through ``--data-cache`` (default ``OUT/data``), instead of each
simulating it. Ctrl-C stops a run cleanly (:mod:`baselines.compare.interrupt`).

This module is the entry point only: it installs the Ctrl-C handling first, so that a
Ctrl-C while the commands' modules (torch, the envs) are still being imported is a clean
stop too, then runs :mod:`baselines.compare.commands`.
"""

from __future__ import annotations

import sys

from baselines.compare.interrupt import StopRequest


def main(argv: list[str] | None = None) -> int:
    """Run ``sa-compare`` with ``argv`` (default: the command line); the exit code."""
    with StopRequest() as stop:
        from baselines.compare.commands import run_command

        return run_command(argv, stop)


if __name__ == "__main__":
    sys.exit(main())
