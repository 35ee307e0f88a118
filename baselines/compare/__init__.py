"""``sa-compare``: the comparison harness (experiments, presets, job runner, reports).

Layout: :mod:`~baselines.compare.presets` (sizes), :mod:`~baselines.compare.streams` (the
passive data the experiments train and score on), :mod:`~baselines.compare.experiments`
(one job function per subcommand; every episode runs in the one loop,
:mod:`sa_agents.rollout`), :mod:`~baselines.compare.validation` (every check before a job
starts), :mod:`~baselines.compare.runner` (serial, process pool or Ray; resume),
:mod:`~baselines.compare.interrupt` (Ctrl-C), :mod:`~baselines.compare.report` (tables,
figures), :mod:`~baselines.compare.commands` and its entry point
:mod:`~baselines.compare.cli`.
"""
