"""The presets: typed override fields with the values they always had, checked on
construction (``--set`` goes through the same checks)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re

import pytest

from baselines.compare.presets import PRESETS, Overrides, PerPlatform, Preset

#: sha256 of ``json.dumps({name: preset.to_dict()}, sort_keys=True)`` for every preset, as
#: it was when the fields were plain dicts: job files record ``to_dict()`` and a rerun
#: resumes only jobs of the same settings, so it must not move.
PRESETS_SHA256 = "482751fab07946c82465647b03130c5dbb5eb6f47dafc0e8b213ac8a63da7c58"


def test_every_preset_keeps_its_values():
    blob = json.dumps({k: p.to_dict() for k, p in PRESETS.items()}, sort_keys=True)
    assert hashlib.sha256(blob.encode()).hexdigest() == PRESETS_SHA256
    assert list(PRESETS) == ["smoke", "quick", "cpu", "paper"]


def test_override_fields_are_typed_and_read_per_platform():
    cpu, smoke = PRESETS["cpu"], PRESETS["smoke"]
    assert isinstance(cpu.planner_overrides, Overrides) and isinstance(cpu.model, PerPlatform)
    assert isinstance(cpu.model["quadx"], Overrides) and cpu.model.kind == "model"
    assert cpu.planner_for("quadx") == {
        "population": 250,
        "action_low": [-math.pi, -math.pi, -0.8, 0.0],
        "action_high": [math.pi, math.pi, 0.8, 0.8],
    }
    assert cpu.planner_for("ugv") == {"population": 250}  # platform_planner: no "*" fallback
    assert cpu.model_for("ugv") == {"max_epochs": 64}  # model: "*" for the others
    assert cpu.model_for("quadx") == {"arch": "mlp", "hidden": 200, "lr_plateau": False,
                                      "max_epochs": 64}  # fmt: skip
    assert cpu.cost_for("quadx")["tilt_limit"] == 0.45 and cpu.cost_for("ugv") == {}
    assert smoke.explore_for("quadx") == {"max_tilt": 0.6} and smoke.explore_for("asv") == {}
    assert smoke.sim_mpc_for("asv") == {"population": 3, "horizon": 3, "replan_every": 2}
    assert dict(**smoke.context_model) == {"hidden": 16, "max_epochs": 2, "members": 2}
    # what a caller gets is a copy: the preset cannot be changed through it
    cpu.model_for("quadx")["hidden"] = 1
    assert cpu.model_for("quadx")["hidden"] == 200


def test_plain_dicts_become_typed_and_compare_equal():
    p = dataclasses.replace(PRESETS["smoke"], model={"*": {"hidden": 8}})
    assert isinstance(p.model, PerPlatform) and p.model_for("ugv") == {"hidden": 8}
    assert p.model == {"*": {"hidden": 8}} and p.to_dict()["model"] == {"*": {"hidden": 8}}
    again = Preset.__new__(Preset)  # a Preset rebuilt from its typed fields keeps them
    fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}
    again.__init__(**fields)
    assert again.to_dict() == p.to_dict()


@pytest.mark.parametrize(
    "change, message",
    [
        ({"detect_steps": -5}, "detect_steps must be an integer >= 1, got -5"),
        ({"pairs": 0}, "pairs must be an integer >= 1, got 0"),
        ({"seeds": 1.5}, "seeds must be an integer >= 1, got 1.5"),
        ({"train_episodes": True}, "train_episodes must be an integer >= 1, got True"),
        ({"quad_data": "hover"}, "quad_data must be one of"),
        (
            {"planner_overrides": {"populaton": 3}},
            "planner overrides: unknown key(s) ['populaton']",
        ),
        (
            {"platform_planner": {"quadx": {"horizn": 3}}},
            "planner overrides: unknown key(s) ['horizn']",
        ),
        ({"model": {"ugv": {"widht": 3}}}, "model overrides: unknown key(s) ['widht']"),
        ({"model": {"": {"hidden": 3}}}, "model: platform names are non-empty strings"),
        ({"cost": ["quadx"]}, "cost: a mapping of platform name -> overrides"),
        ({"explore": {"quadx": 0.6}}, "explore overrides must be a mapping"),
        ({"model": PerPlatform("cost", {})}, "model holds cost overrides, not model"),
    ],
)
def test_bad_values_are_refused(change, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        dataclasses.replace(PRESETS["smoke"], **change)
