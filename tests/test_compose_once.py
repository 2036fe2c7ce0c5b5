"""A single ``dough run`` composes its config once, and the config is the one Hydra's
second composition gives."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from hydra import initialize_config_module
from hydra._internal.hydra import Hydra
from hydra.core.global_hydra import GlobalHydra
from hydra.types import RunMode
from omegaconf import OmegaConf

from dough_framework import compose_once
from dough_framework.app import search_path_overrides, store_configs
from dough_framework.plugin_manager import build_plugin_manager


@pytest.fixture(scope="module")
def internal() -> list[str]:
    pm = build_plugin_manager()
    store_configs(pm)
    return search_path_overrides(pm)


@pytest.fixture()
def hydra() -> Iterator[Hydra]:
    GlobalHydra.instance().clear()
    with initialize_config_module("dough_framework.conf", version_base="1.3"):
        yield GlobalHydra.instance().hydra  # type: ignore[misc]


def counting(hydra: Hydra) -> list[int]:
    """Count the compositions the loader really does."""
    loader: Any = hydra.config_loader
    calls = [0]
    impl = loader._load_configuration_impl

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        return impl(*args, **kwargs)

    loader._load_configuration_impl = counted
    return calls


def plain(cfg: Any) -> Any:
    return OmegaConf.to_container(cfg, resolve=False)


@pytest.mark.parametrize(
    "overrides", [["max_rolls=0"], ["seed=3", "start_point=centroid_2d", "hydra.job.name=x"]]
)
def test_a_run_composes_once_and_gets_hydras_config(
    hydra: Hydra, internal: list[str], overrides: list[str]
) -> None:
    args = [*internal, *overrides]
    reference = hydra.compose_config("config", [*args, compose_once.MODE_RUN], RunMode.RUN)
    calls = counting(hydra)
    assert compose_once.get_mode(hydra, "config", args) is None  # as Hydra's: unset
    cfg = hydra.compose_config("config", [*args, compose_once.MODE_RUN], RunMode.RUN)
    assert calls[0] == 1
    assert plain(cfg) == plain(reference)
    assert cfg.hydra.overrides.hydra[-1] == compose_once.MODE_RUN
    again = hydra.compose_config("config", [*args, compose_once.MODE_RUN], RunMode.RUN)
    assert calls[0] == 2 and plain(again) == plain(reference)  # kept for one run only


@pytest.mark.parametrize(
    ("overrides", "mode"),
    [(["seed=0,1"], None), (["experiment=A"], RunMode.MULTIRUN), (["hydra.mode=RUN"], RunMode.RUN)],
)
def test_the_mode_is_hydras(
    hydra: Hydra, internal: list[str], overrides: list[str], mode: RunMode | None
) -> None:
    args = [*internal, *overrides]
    assert compose_once._HYDRA_GET_MODE(hydra, "config", args) == mode  # Hydra's own
    assert compose_once.get_mode(hydra, "config", args) == mode


def test_a_sweep_keeps_nothing(hydra: Hydra, internal: list[str]) -> None:
    for overrides in (["seed=0,1"], ["experiment=A"]):
        compose_once.get_mode(hydra, "config", [*internal, *overrides])
        assert "load_configuration" not in vars(hydra.config_loader)  # the loader's own
