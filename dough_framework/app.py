"""The Hydra application behind ``dough run``.

Every registered plugin becomes an option of its config group: its params dataclass is
stored in Hydra's ConfigStore (``group=<kind>, name=<plugin>``) before composition, so
``start_point=highest_point`` selects a plugin, a typo prints Hydra's "Available
options", and ``start_point.k=abc`` is refused with the key named.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra import compose, initialize_config_module
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from dough_framework import compose_once
from dough_framework.config import RunParams
from dough_framework.errors import ConfigError, DoughError, os_error_line
from dough_framework.experiments import ray_launcher, sweep_cache, sweep_check
from dough_framework.experiments.sweep_progress import FAILED_FILE, read_sweep
from dough_framework.hydra_front import (
    completion_line,
    help_node,
    hidden_removed,
    hydra_argv,
    refuse_hidden,
    refuse_unknown_observers,
)
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.registry import KINDS
from dough_framework.sim.materials import MaterialParams
from dough_framework.validation import check_params

CONFIG_PATH = "pkg://dough_framework.conf"

#: Exit codes of ``dough run`` (docs/ARCHITECTURE.md, "Bad input"): 0 for a run that
#: ended normally (time limit, target IoU, max rolls, no plan, a stop plugin), else by
#: the stop reason's prefix; 2 for bad input (config, files); 130 when interrupted.
EXIT_CODES: dict[str, int] = {
    "sensor failed": 3,
    "perception failed": 4,
    "vetoed": 5,
    "actuator failed": 6,
    "roll failed": 7,
}
#: Exit code of a sweep (``-m``) in which a run failed (raised, or ended on a failure).
SWEEP_FAILED = 8
#: In a sweep, each job's console lines (the progress observer's) go to this file in
#: its folder; the console shows the sweep's progress.
CONSOLE_FILE = "console.log"
_FAILED_JOBS: list[str] = []


def exit_code(stop_reason: str) -> int:
    """The exit code of a run that ended with ``stop_reason`` (0: not a failure)."""
    prefix, colon, _ = stop_reason.partition(":")
    return EXIT_CODES.get(prefix, 0) if colon else 0


def store_configs(pm: DoughPluginManager) -> None:
    """Put the run schema and every plugin's params into Hydra's ConfigStore."""
    cs = ConfigStore.instance()
    cs.store(name="run_base", node=RunParams)
    cs.store(group="material", name="base", node=MaterialParams)
    for kind, group in KINDS.items():
        for entry in pm.registry(kind).entries():
            node = entry.config(name=entry.name)
            if kind == "observers":
                cs.store(group=group, name=entry.name, node=node, package=f"observers.{entry.name}")
            else:
                cs.store(group=group, name=entry.name, node=node)


def resolved(cfg: DictConfig) -> dict[str, Any]:
    """The composed config as plain data (what plugins see as ``ctx.config``)."""
    data = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    assert isinstance(data, dict)
    return {str(k): v for k, v in data.items()}


def search_path_overrides(pm: DoughPluginManager) -> list[str]:
    """The ``hydra.searchpath`` override for the presets that plugins ship."""
    paths = [path for paths in pm.hook.dough_config_paths() if paths for path in paths]
    return [f"hydra.searchpath=[{','.join(paths)}]"] if paths else []


def compose_config(
    overrides: list[str] | None = None, pm: DoughPluginManager | None = None
) -> dict[str, Any]:
    """The resolved run config for ``overrides``, composed as ``dough run`` would (for
    library use: tests, calibration, replay)."""
    pm = pm or build_plugin_manager()
    store_configs(pm)
    GlobalHydra.instance().clear()
    with initialize_config_module("dough_framework.conf", version_base="1.3"):
        cfg = compose(
            config_name="config", overrides=[*search_path_overrides(pm), *(overrides or [])]
        )
    return resolved(cfg)


#: The plugin manager :func:`main` built for its configs, handed to the first run of this
#: process; later runs build their own (a manager holds one run's observers and historic
#: hook calls). A sweep worker gets an unused copy of it with every job: ``hydra.main``
#: wraps :func:`hydra_run`, so loky pickles the task function by value, this list with it.
_MAIN_PM: list[DoughPluginManager] = []


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="config")
def hydra_run(cfg: DictConfig) -> float | None:
    """One run (one job of a sweep)."""
    output_dir = Path(HydraConfig.get().runtime.output_dir)
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    pm = _MAIN_PM.pop() if _MAIN_PM else build_plugin_manager()
    with contextlib.ExitStack() as stack:
        if multirun:
            output_dir.mkdir(parents=True, exist_ok=True)
            console = stack.enter_context((output_dir / CONSOLE_FILE).open("w"))
            stack.enter_context(contextlib.redirect_stdout(console))
        return _run(cfg, output_dir, multirun, pm)


def _run(cfg: DictConfig, output_dir: Path, multirun: bool, pm: DoughPluginManager) -> float | None:
    try:
        refuse_hidden(HydraConfig.get().runtime.choices)  # e.g. material=base
        check_params(cfg)  # every number finite and in its declared range, key named
        result = run_episode(resolved(cfg), output_dir, pm)
    except DoughError as exc:
        if not multirun:  # one line, not Hydra's traceback
            print(f"dough run: error: {exc}", file=sys.stderr)
            sys.exit(2)
        (output_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
        print(f"run in {output_dir} failed: {exc}", file=sys.stderr)
        return None
    except Exception as exc:
        if not multirun and isinstance(exc, OSError) and exc.filename:  # a path, one line
            print(f"dough run: error: {os_error_line(exc)}", file=sys.stderr)
            sys.exit(2)
        if not multirun:
            raise
        (output_dir / "error.txt").write_text(traceback.format_exc())
        print(f"run in {output_dir} failed; see {output_dir / 'error.txt'}", file=sys.stderr)
        return None
    code = exit_code(result.stop_reason)
    if code and not multirun:
        print(f"dough run: {result.stop_reason} (exit code {code})", file=sys.stderr)
        sys.exit(code)
    if code:  # the sweep counts it failed (its results stay in the sweep's report)
        (output_dir / FAILED_FILE).write_text(f"{result.stop_reason}\n")
    last = next((r.metrics for r in reversed(result.records) if r.metrics is not None), None)
    return None if last is None else last.iou


def main(overrides: list[str]) -> int:
    """``dough run [overrides]``: compose the config and run (or sweep with ``-m``)."""
    pm = build_plugin_manager()
    try:
        refuse_unknown_observers(overrides, pm.registry("observers").names())
    except ConfigError as exc:
        print(f"dough run: error: {exc}", file=sys.stderr)
        return 2
    store_configs(pm)
    ConfigStore.instance().store(group="hydra/help", name="dough", node=help_node(pm))
    _MAIN_PM[:] = [pm]
    sweep_check.install()  # a sweep checks a covering subset of its jobs up front
    sweep_cache.install()  # a worker composes each set of group choices once
    compose_once.install()  # a run composes its config once, not twice
    argv = sys.argv
    internal = search_path_overrides(pm)
    if "-sc" in overrides or "--shell-completion" in overrides:
        line, _ = completion_line(os.environ.get("COMP_LINE", ""), [])
        if line is not None:  # Hydra completes the words after `dough`
            os.environ["COMP_LINE"] = line
        sys.argv = ["dough", *hydra_argv(overrides, internal)]  # scripts for `dough`
    else:
        internal += [
            f"+hydra.callbacks.exit_status._target_={__name__}.SweepExitStatus",
            f"+hydra.callbacks.output_folder._target_={__name__}.OutputFolderCheck",
            "hydra/help=dough",
            "hydra.job.name=dough",
        ]
        sys.argv = ["dough run", *hydra_argv(overrides, internal)]
    _FAILED_JOBS.clear()
    try:
        if any(a.startswith("query=") for a in overrides):
            print(hidden_removed(_captured(hydra_run)))
        else:
            hydra_run()
    finally:
        sys.argv = argv
    if not _FAILED_JOBS:
        return 0
    print(
        f"dough run: {len(_FAILED_JOBS)} run(s) of the sweep failed: {', '.join(_FAILED_JOBS)}",
        file=sys.stderr,
    )
    return SWEEP_FAILED


def _captured(func: Any) -> str:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        func()
    return out.getvalue()


def shell_completion(args: list[str], commands: list[str]) -> int:
    """``dough -sc ...`` (what the installed completion calls): Hydra's completion for
    ``dough run ...``, the subcommand names for the word after ``dough``."""
    line, offered = completion_line(os.environ.get("COMP_LINE", ""), commands)
    query = next((a.removeprefix("query=") for a in args if a.startswith("query=")), None)
    if query is not None and line is None:
        print(("\n" if query == "fish" else " ").join(offered))
        return 0
    return main(args)


class OutputFolderCheck(Callback):
    """Hydra callback (:func:`main` adds it): the run's or the sweep's folder is made
    before anything runs, and one that cannot be is one line, not Hydra's traceback
    (the folder resolves as Hydra's own will: ``${now:...}`` is cached on the config)."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        _make_folder(str(config.hydra.run.dir), "hydra.run.dir")

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        _make_folder(str(config.hydra.sweep.dir), "hydra.sweep.dir")


def _make_folder(folder: str, key: str) -> None:
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(
            f"dough run: error: {key}={folder}: {exc.strerror}; give a folder that can be made",
            file=sys.stderr,
        )
        sys.exit(2)


class SweepExitStatus(Callback):
    """Hydra callback (:func:`main` adds it): launches Ray sweeps through
    :mod:`~dough_framework.experiments.ray_launcher`; collects the failed jobs of a sweep
    (a run that raised, ``error.txt``, or ended on a failure, ``failed.txt``)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        ray_launcher.install(config)  # Ray: the cluster checked first, job folders back

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        state = read_sweep(Path(str(config.hydra.sweep.dir)))
        _FAILED_JOBS.extend(str(job.path) for job in state.jobs if job.state == "failed")
