"""How ``dough run`` launches on Ray (``hydra/launcher=ray_local`` and ``ray_cluster``).

hydra-ray-launcher runs each job wherever Ray schedules it and brings back only the
job's return value: on a cluster without a shared file system every job folder
(recording, CSV log, ``.hydra/``, status) stays on the node that ran it, under that
node's working directory. :func:`install` (``dough run`` calls it when a sweep on
Ray starts) replaces the launcher's core by :func:`launch`: the same jobs, but each
packs its folder into its result and the driver unpacks it into its own sweep folder
(a folder already there file for file, as on a shared file system, is left alone).
Before starting Ray it checks the address of an existing cluster, so an unreachable
one fails at once with one line instead of Ray's retries. Ray itself is imported only
when a sweep launches on it.
"""

from __future__ import annotations

import io
import logging
import socket
import sys
import tarfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, configure_log, filter_overrides, setup_globals
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger(__name__)

#: Seconds to wait for a cluster's address to accept a connection.
CONNECT_TIMEOUT_S = 5.0
#: The launcher's own default, for CI-sized machines (hydra-ray-launcher 1.2.2); a
#: running cluster refuses it, so ray_cluster.yaml sets it to null.
OBJECT_STORE_BYTES = 78_643_200


def address_problem(address: str | None, timeout_s: float = CONNECT_TIMEOUT_S) -> str | None:
    """Why ``ray.init(address=...)`` cannot reach a cluster (None: it may; a new local
    instance, ``auto`` and ``local`` are Ray's own to resolve)."""
    if address in (None, "", "auto", "local"):
        return None
    text = str(address)
    host, _, port = text.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return f"Ray address {text!r} is not HOST:PORT; set RAY_ADDRESS=HEAD:6379"
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        return (
            f"no Ray cluster answers at {text} ({reason}); start one (`ray start --head` "
            "on the head node) or point RAY_ADDRESS at its HEAD:6379"
        )
    return None


def pack(folder: Path) -> bytes:
    """The job folder as an uncompressed tar (its recordings are compressed already)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        tar.add(folder, arcname=".")
    return buffer.getvalue()


def unpack(archive: bytes, folder: Path) -> bool:
    """Unpack a job's archive into ``folder``; False when every file is there already
    with its size and time (a shared file system): nothing is written then."""
    with tarfile.open(fileobj=io.BytesIO(archive), mode="r") as tar:
        members = [m for m in tar.getmembers() if m.isfile()]
        if all(_same_file(folder / m.name, m) for m in members):
            return False
        folder.mkdir(parents=True, exist_ok=True)
        tar.extractall(folder, filter="data")
    return True


def _same_file(path: Path, member: tarfile.TarInfo) -> bool:
    if not path.is_file():
        return False
    stat = path.stat()
    return stat.st_size == member.size and int(stat.st_mtime) == int(member.mtime)


def run_and_pack(
    hydra_context: HydraContext,
    sweep_config: DictConfig,
    task_function: TaskFunction,
    singleton_state: dict[Any, Any],
) -> tuple[JobReturn, str, bytes]:
    """On the worker: run the job as hydra-ray-launcher does (callbacks included), then
    pack its folder; returns the job's result, its folder relative to the sweep folder
    and the archive."""
    from hydra_plugins.hydra_ray_launcher._launcher_util import _run_job

    ret = _run_job(hydra_context, sweep_config, task_function, singleton_state)
    hydra_cfg = ret.hydra_cfg.hydra  # type: ignore[union-attr]
    out = Path(str(hydra_cfg.runtime.output_dir))
    subdir = out.relative_to(Path(str(hydra_cfg.sweep.dir)).absolute())
    return ret, subdir.as_posix(), pack(out)


def launch(
    launcher: Any, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
) -> Sequence[JobReturn]:
    """hydra-ray-launcher's ``_core.launch``, checking the cluster first and bringing
    every job folder back into the driver's sweep folder."""
    import ray
    from hydra_plugins.hydra_ray_launcher._launcher_util import start_ray

    assert launcher.config is not None and launcher.hydra_context is not None
    assert launcher.task_function is not None
    address = launcher.ray_cfg.init.get("address")
    problem = address_problem(None if address is None else str(address))
    if problem is not None:
        _fail(problem)
    setup_globals()
    configure_log(launcher.config.hydra.hydra_logging, launcher.config.hydra.verbose)
    sweep_dir = Path(str(launcher.config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    log.info(f"Ray Launcher is launching {len(job_overrides)} jobs, sweep dir: {sweep_dir}")
    launcher.ray_cfg.init.setdefault("object_store_memory", OBJECT_STORE_BYTES)
    try:
        start_ray(launcher.ray_cfg.init)
    except ConnectionError as exc:
        _fail(f"cannot connect to Ray at {address}: {str(exc).splitlines()[0]}")
    options = OmegaConf.to_container(launcher.ray_cfg.remote, resolve=True) or {}
    assert isinstance(options, dict)
    kwargs = {str(k): v for k, v in options.items()}
    remote = ray.remote(**kwargs)(run_and_pack) if kwargs else ray.remote(run_and_pack)
    refs = []
    for idx, overrides in enumerate(job_overrides, start=initial_job_idx):
        log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
        sweep_config = launcher.hydra_context.config_loader.load_sweep_config(
            launcher.config, list(overrides)
        )
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = f"job_id_for_{idx}"
            sweep_config.hydra.job.num = idx
        refs.append(
            remote.remote(
                launcher.hydra_context, sweep_config, launcher.task_function, Singleton.get_state()
            )
        )
    returns = []
    for ref in refs:
        ret, subdir, archive = ray.get(ref)
        if unpack(archive, sweep_dir / subdir):
            log.info(f"copied job folder {subdir} from its worker into {sweep_dir}")
        returns.append(ret)
    return returns


def install(config: DictConfig) -> None:
    """Make hydra-ray-launcher launch through :func:`launch` when ``config`` (a sweep's)
    launches on it. Called at the sweep's start: Hydra's plugin scan re-executes the
    launcher's public module, its private ``_core`` (which imports Ray) stays."""
    if not str(config.hydra.launcher.get("_target_", "")).endswith(".RayLauncher"):
        return
    from hydra_plugins.hydra_ray_launcher import _core

    _core.launch = launch


def _fail(message: str) -> None:
    """One line and exit code 2 (bad input), as ``dough run`` does for a bad config."""
    print(f"dough run: error: {message}", file=sys.stderr)
    sys.exit(2)
