"""``sa-compare``: the comparison harness (experiments, presets, job runner, reports).

Layout: :mod:`~baselines.compare.presets` (sizes), :mod:`~baselines.compare.experiments`
(one job function per subcommand; every episode runs in the one loop,
:mod:`sa_agents.rollout`), :mod:`~baselines.compare.runner` (process pool / Ray, resume),
:mod:`~baselines.compare.report` (tables, figures), :mod:`~baselines.compare.cli`.
"""
