"""A sweep job's config from the per-worker cache is the config Hydra composes for it."""

from __future__ import annotations

import itertools
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hydra._internal.hydra import Hydra
from hydra._internal.utils import create_config_search_path
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import ConfigCompositionException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from dough_framework.app import CONFIG_PATH, search_path_overrides, store_configs
from dough_framework.experiments import sweep_cache
from dough_framework.experiments.sweep_cache import JobConfigs
from dough_framework.plugin_manager import build_plugin_manager


@pytest.fixture
def sweep_master() -> Iterator[tuple[Hydra, DictConfig]]:
    """Hydra and a sweep's master config, as ``dough run -m`` composes them."""
    pm = build_plugin_manager()
    store_configs(pm)
    GlobalHydra.instance().clear()
    hydra = Hydra.create_main_hydra2("dough", create_config_search_path(CONFIG_PATH))
    overrides = [*search_path_overrides(pm), "hydra.sweep.dir=/tmp/sweep", "seed=0,1"]
    overrides += ["hydra.sweep.subdir=${hydra.job.override_dirname}"]  # kept unresolved
    master = hydra.compose_config("config", overrides, run_mode=RunMode.MULTIRUN)
    yield hydra, master
    GlobalHydra.instance().clear()


def _yaml(cfg: DictConfig) -> str:
    return OmegaConf.to_yaml(cfg)


def test_cached_job_configs_are_hydras_own(sweep_master: tuple[Hydra, DictConfig]) -> None:
    hydra, master = sweep_master
    jobs = [
        [f"shrink={s}", f"seed={k}", f"t_max={t}"]
        for s, k, t in itertools.product(("disabled", "side"), range(3), (120.0, 300))
    ]
    jobs += [["material=plasticine", "seed=4", "material.flow_stress_pa=1000.5"]]
    jobs += [["material=plasticine", "seed=5", "material.flow_stress_pa=2000"]]
    jobs += [["seed=6", "material.name=x", "material=kinetic_sand"]]
    jobs += [["seed=7", "+extra=1"], ["seed=8", "+extra=2"], ["seed=9", "seed=10"]]
    jobs += [["seed=11", "hydra.job.config.override_dirname.exclude_keys=[seed]"]]
    jobs += [["seed=12", "hydra.job.config.override_dirname.exclude_keys=[seed]"]]
    cached = JobConfigs(hydra.config_loader, "test")
    for job in jobs:
        want = hydra.config_loader.load_sweep_config(master, list(job))
        got = cached.load_sweep_config(master, list(job))
        assert _yaml(got) == _yaml(want), job
        assert got is not want
    # the cache served the repeated combinations (and nothing is shared between jobs)
    assert len(sweep_cache._CACHE.configs) < len(jobs)
    got = cached.load_sweep_config(master, ["shrink=disabled", "seed=0", "t_max=300"])
    got.seed = 99
    again = cached.load_sweep_config(master, ["shrink=disabled", "seed=0", "t_max=300"])
    assert again.seed == 0


def test_a_bad_plain_value_fails_as_in_hydra(sweep_master: tuple[Hydra, DictConfig]) -> None:
    hydra, master = sweep_master
    cached = JobConfigs(hydra.config_loader, "bad")
    cached.load_sweep_config(master, ["seed=1"])
    with pytest.raises(ConfigCompositionException, match="seed=abc"):
        hydra.config_loader.load_sweep_config(master, ["seed=abc"])
    with pytest.raises(ConfigCompositionException, match="seed=abc"):
        cached.load_sweep_config(master, ["seed=abc"])


def test_a_sweep_writes_each_jobs_hydra_files_as_composed(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", "run", "-m", "seed=0,1,2"]
        + ["shrink=disabled,side", "max_rolls=0", "observers=[]"]
        + ["hydra.launcher.n_jobs=1", f"hydra.sweep.dir={sweep}"],
        check=True,
        capture_output=True,
        timeout=300,
    )
    jobs = sorted(sweep.glob("*/.hydra/overrides.yaml"))
    assert len(jobs) == 6
    for path in jobs:
        overrides = [str(line) for line in OmegaConf.load(path)]
        config = OmegaConf.load(path.with_name("config.yaml"))
        hydra = OmegaConf.load(path.with_name("hydra.yaml")).hydra
        values = dict(line.split("=", 1) for line in overrides)
        assert str(config.seed) == values["seed"]
        assert hydra.runtime.choices.shrink == values["shrink"]
        assert list(hydra.overrides.task) == list(overrides)
        assert hydra.job.override_dirname == ",".join(sorted(overrides))
