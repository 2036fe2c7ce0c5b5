"""The experiment configs compose into the paper's grids, every job of a grid lands in
its experiment in the report, and the launcher configs compose."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_module
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from dough_framework.app import search_path_overrides, store_configs
from dough_framework.experiments.conditions import FACTORS, Condition
from dough_framework.experiments.definitions import EXPERIMENTS, synthetic_deformation
from dough_framework.experiments.sweep_progress import sweep_grid_size
from dough_framework.plugin_manager import build_plugin_manager

CONF = Path(__file__).resolve().parents[1] / "conf"
GRID_SIZES = {"A": 27, "B": 18, "C": 6, "D": 120, "E": 9, "F": 9}
#: Seeds per condition: the paper's N = 3; D counts only runs where a shrink fired.
SEEDS = {"D": 30}
Compose = Callable[[list[str]], DictConfig]


def _experiment_override(name: str) -> str:
    """``experiment=X`` once conf/config.yaml lists the group in its defaults (then
    ``dough run experiment=X`` works), ``+experiment=X`` until then."""
    defaults = yaml.safe_load((CONF / "config.yaml").read_text())["defaults"]
    listed = any(isinstance(d, dict) and "experiment" in d for d in defaults)
    return f"{'' if listed else '+'}experiment={name}"


@pytest.fixture(scope="module")
def composer() -> Iterator[Compose]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()
    store_configs(pm)
    GlobalHydra.instance().clear()
    with initialize_config_module("dough_framework.conf", version_base="1.3"):

        def _compose(overrides: list[str]) -> DictConfig:
            return compose(
                config_name="config",
                overrides=[*search_path_overrides(pm), *overrides],
                return_hydra_config=True,
            )

        yield _compose
    GlobalHydra.instance().clear()


def _jobs(cfg: DictConfig) -> list[list[str]]:
    """The jobs Hydra's own basic sweeper makes of a composed multirun config."""
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    assert isinstance(params, dict)
    items = [f"{k!s}={v!s}" for k, v in params.items()] + list(cfg.hydra.overrides.task)
    parsed = OverridesParser.create().parse_overrides(items)
    (batch,) = BasicSweeper.split_arguments(parsed, None)
    return batch


@pytest.mark.parametrize("name", sorted(GRID_SIZES))
def test_experiment_grid(composer: Compose, name: str) -> None:
    cfg = composer([_experiment_override(name)])
    assert cfg.hydra.mode.name == "MULTIRUN"
    assert "JoblibLauncher" in cfg.hydra.launcher._target_ and cfg.hydra.launcher.n_jobs == -1
    assert "sweep_progress" in cfg.hydra.callbacks
    assert f"experiments/{name}/" in cfg.hydra.sweep.dir
    jobs = _jobs(cfg)
    assert len(jobs) == GRID_SIZES[name] == sweep_grid_size(cfg)
    assert cfg.t_max == 300.0 and cfg.max_rolls is None
    experiment = next(e for e in EXPERIMENTS if e.name == name)
    fixed = {f: cfg.hydra.runtime.choices[f] for f in FACTORS}
    conditions = set()
    for job in jobs:
        values = _values(job)
        assert int(values.pop("seed")) in range(SEEDS.get(name, 3))
        cond = Condition(**{f: values.get(f, fixed[f]) for f in FACTORS})
        assert experiment.matches(cond), (name, cond)  # the report puts the job in its experiment
        conditions.add(cond)
    assert len(conditions) == GRID_SIZES[name] // SEEDS.get(name, 3)
    # the last job composed as the sweeper would: its choices reach the run config
    values = _values(jobs[-1])
    job_cfg = composer(jobs[-1])
    assert job_cfg.seed == int(values["seed"])
    assert {f: job_cfg.hydra.runtime.choices[f] for f in FACTORS} == {
        f: values.get(f, fixed[f]) for f in FACTORS
    }


def _values(job: list[str]) -> dict[str, str]:
    return dict(o.split("=", 1) for o in job if not o.lstrip("+").startswith("experiment="))


@pytest.mark.parametrize(
    ("launcher", "target", "module"),
    [
        ("local", "JoblibLauncher", "hydra_plugins.hydra_joblib_launcher"),
        ("ray_local", "RayLauncher", "hydra_plugins.hydra_ray_launcher"),
        ("ray_cluster", "RayLauncher", "hydra_plugins.hydra_ray_launcher"),
        ("slurm", "SlurmLauncher", "hydra_plugins.hydra_submitit_launcher"),
    ],
)
def test_launcher_configs_compose(
    composer: Compose, launcher: str, target: str, module: str
) -> None:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} not installed (extras: pip install 'dough-framework[ray,slurm]')")
    cfg = composer([_experiment_override("C"), f"hydra/launcher={launcher}"])
    assert cfg.hydra.launcher._target_.endswith(target)
    if launcher == "ray_local":
        assert cfg.hydra.launcher.ray.init._node_ip_address == "127.0.0.1"
    if launcher == "ray_cluster":
        assert cfg.hydra.launcher.ray.init.object_store_memory is None
    if launcher == "slurm":
        assert cfg.hydra.launcher.cpus_per_task == 1


def test_dcd_synthetic_deformation_lowers_the_loss() -> None:
    result = synthetic_deformation()
    loss = result.loss
    assert len(loss) == result.params.steps + 1
    assert np.all((loss >= 0.0) & (loss <= 1.0))
    assert loss[-1] < 0.6 * loss[0]
    # the cloud flattens toward the target's height and spreads out
    assert result.deformed[:, 2].mean() < 0.5 * result.source[:, 2].mean()
    radius = np.hypot(result.deformed[:, 0], result.deformed[:, 1])
    assert (
        np.percentile(radius, 95) > 1.3 * np.hypot(result.source[:, 0], result.source[:, 1]).max()
    )


def test_experiment_g_points_to_dough_tactile(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", "run", _experiment_override("G")]
        + [f"hydra.run.dir={tmp_path / 'g'}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "experiment G is not a rolling run: use `dough tactile`" in proc.stderr
    assert not (tmp_path / "g" / "log.csv").exists()  # nothing ran
