"""Every check ``sa-compare`` makes before a job starts or a file is written.

A run is refused (``ValueError``, one line: the CLI prints it and exits 2) for an unknown,
repeated or unsuitable experiment / env / method combination: each env is read through its
platform descriptor (``sa_envs.platform_for``: its platform name and task type) and each
method through its registry entry (:class:`baselines.methods.MethodInfo`: the experiments
and platforms it serves). Preset values (``--set``) are checked by
:class:`~baselines.compare.presets.Preset` itself.
"""

from __future__ import annotations

import typing

from baselines.compare.experiments.detection import DETECTORS
from baselines.methods import METHODS, PRESET_METHOD, identifier_preset_of, method_info
from sa_envs.core.platform import GatesTarget, GoalTarget

#: The task an experiment's envs must have (``platform.task``'s return type): ``navigate``
#: drives to start/goal pairs, so a gates task (the quadrotor) would give nonsense metrics;
#: ``quadx`` flies a gates course and reads the gates env's step limit.
REQUIRED_TASK: dict[str, type] = {"navigate": GoalTarget, "quadx": GatesTarget}


def check_methods(experiment: str, methods: list[str]) -> None:
    """``ValueError`` for a method the experiment cannot run (unknown, repeated, or one whose
    registry entry does not serve the experiment)."""
    if not methods:
        raise ValueError(f"{experiment}: no method given")
    twice = sorted({m for m in methods if methods.count(m) > 1})
    if twice:
        raise ValueError(f"{experiment}: method(s) {twice} given more than once")
    if experiment == "detect":  # detectors, or identifier presets (checked per platform)
        return
    bad = [m for m in methods if m not in METHODS and not _names_a_preset(m)]
    if bad:
        raise ValueError(
            f"{experiment}: unknown method(s) {bad}; choose from {', '.join(METHODS)} "
            f"or {PRESET_METHOD}<identifier preset>"
        )
    for m in methods:
        info = method_info(m)
        if experiment not in info.experiments:
            raise ValueError(f"{experiment}: {info.refusal(experiment, '')}")


def _names_a_preset(method: str) -> bool:
    return bool(identifier_preset_of(method))


def check_presets(experiment: str, envs: list[str], methods: list[str]) -> None:
    """``ValueError`` for an identifier preset (a detect method other than the built-in
    detectors, or ``SA-PETS:<preset>``) that an env's platform does not have."""
    import sa_envs
    from sa_agents.situation.presets import identifier_presets

    for env_id in envs:
        platform = sa_envs.platform_for(env_id)
        have = identifier_presets(platform)
        for m in methods:
            name = m if experiment == "detect" else identifier_preset_of(m)
            if name is None or (experiment == "detect" and m in DETECTORS):
                continue
            if name not in have:
                if experiment == "detect":
                    what, choices = "detector or identifier preset", [*DETECTORS, *have]
                else:
                    what, choices = "identifier preset", list(have)
                choices = list(dict.fromkeys(choices))
                raise ValueError(
                    f"{experiment} on {env_id}: unknown {what} {name!r}; "
                    f"the {platform.name} platform has {', '.join(choices)}"
                )


def task_type(env_id: str) -> type:
    """The class of the task ``env_id``'s platform descriptor returns: read from the task
    function's return annotation, or by resetting the env where it has none."""
    import sa_envs

    platform = sa_envs.platform_for(env_id)
    try:
        hint = typing.get_type_hints(platform.task).get("return")
    except (NameError, TypeError):
        hint = None
    if isinstance(hint, type):
        return hint
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        _, info = env.reset(seed=0)
        return type(platform.task(env.unwrapped, info))
    finally:
        env.close()


def check_envs(experiment: str, envs: list[str]) -> None:
    """``ValueError`` for an unknown, repeated or (for the experiment's task) unsuitable env,
    or one without a platform descriptor."""
    import gymnasium as gym

    import sa_envs

    if not envs:
        raise ValueError(f"{experiment}: no env given")
    bad = [e for e in envs if e not in sa_envs.ENV_IDS and e not in gym.registry]
    if bad:
        raise ValueError(
            f"unknown env(s) {bad}; choose from {', '.join(sa_envs.ENV_IDS)}, or register your "
            "own in a module and name it with --import"
        )
    for env_id in envs:
        try:
            sa_envs.platform_for(env_id)
        except TypeError as e:
            raise ValueError(f"{env_id}: {e}") from None
    twice = sorted({e for e in envs if envs.count(e) > 1})
    if twice:
        raise ValueError(f"{experiment}: env(s) {twice} given more than once")
    need = REQUIRED_TASK.get(experiment)
    if need is None:
        return
    for env_id in envs:
        got = task_type(env_id)
        if not issubclass(got, need):
            fit = [e for e in sa_envs.ENV_IDS if issubclass(task_type(e), need)]
            raise ValueError(
                f"{experiment} needs envs whose platform task is a {need.__name__}; {env_id} "
                f"has a {got.__name__} task. Choose from {', '.join(fit)}"
            )


def check_platforms(experiment: str, envs: list[str], methods: list[str]) -> None:
    """``ValueError`` for a method that cannot drive one of the envs' platforms."""
    if experiment == "detect":
        return
    import sa_envs

    for env_id in envs:
        platform = sa_envs.platform_for(env_id).name
        for m in methods:
            why = method_info(m).refusal(experiment, platform)
            if why is not None:
                raise ValueError(f"{experiment} on {env_id}: {why}")


def check_run(experiment: str, envs: list[str], methods: list[str]) -> None:
    """Every (experiment, env, method) check, in the order a user fixes them."""
    check_methods(experiment, methods)
    check_envs(experiment, envs)
    check_presets(experiment, envs, methods)
    check_platforms(experiment, envs, methods)
