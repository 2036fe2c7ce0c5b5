"""Config hydration: the direct path (values Hydra already typed) builds exactly what
OmegaConf's converting path builds, and everything else takes the converting path."""

from __future__ import annotations

import dataclasses

import pytest
from omegaconf import OmegaConf

from dough_framework.app import compose_config
from dough_framework.config import RunParams
from dough_framework.errors import ConfigError
from dough_framework.registry import KINDS
from dough_framework.testing import plugin_manager
from dough_framework.validation import typed_node, typed_params

PM = plugin_manager()
CONFIG = compose_config(["observers=[recorder,report]"], PM)


def _slow(schema: type, values: dict) -> object:
    return OmegaConf.to_object(typed_node(OmegaConf.structured(schema), values))


@pytest.mark.parametrize(
    "kind", ["policies", "start_points", "end_points", "shrink", "sensors", "actuators", "targets"]
)
def test_the_composed_sections_hydrate_the_same_both_ways(kind: str) -> None:
    section = dict(CONFIG[KINDS[kind]])
    entry = PM.registry(kind).get(section["name"])
    fast = typed_params(entry.config, section)
    assert fast == _slow(entry.config, section)
    assert all(
        not isinstance(getattr(fast, f.name), dict)
        for f in dataclasses.fields(fast)
        if dataclasses.is_dataclass(f.type) or f.name in ("camera", "dough", "timing")
    )


def test_run_params_hydrate_the_same_both_ways() -> None:
    own = {k: v for k, v in CONFIG.items() if k in {"seed", "t_max", "press", "perception"}}
    assert typed_params(RunParams, own) == _slow(RunParams, own)


def test_values_that_need_converting_are_converted() -> None:
    entry = PM.registry("start_points").get("highest_point")
    params = typed_params(entry.config, {"name": "highest_point", "neighbours": "3"})
    assert params.neighbours == 3
    run = typed_params(RunParams, {"t_max": 20})
    assert run.t_max == 20.0 and isinstance(run.t_max, float)


def test_errors_name_the_full_key_on_either_path() -> None:
    with pytest.raises(ConfigError, match=r"sensor\.camera\.width"):
        PM.registry("sensors").params("sim", {"camera": {"width": 100000}})
    with pytest.raises(ConfigError, match=r"sensor\.camera\.width"):
        PM.registry("sensors").params("sim", {"camera": {"width": "wide"}})


def test_a_top_level_key_nothing_reads_is_refused_with_the_closest_one() -> None:
    """`dough run +max_roll=3` composes (a `+` may add any key) and would run 44 rolls."""
    RunParams.from_config(CONFIG)  # every key of the default run is read
    with pytest.raises(ConfigError, match=r"max_roll \(did you mean max_rolls\?\)"):
        RunParams.from_config({**CONFIG, "max_roll": 3})
    with pytest.raises(ConfigError, match=r"unknown top-level config key zzz: nothing"):
        RunParams.from_config({**CONFIG, "zzz": 1})
