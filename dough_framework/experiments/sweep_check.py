"""The sweep's up-front config check, on as few compositions as cover every swept value.

Before launching, Hydra's basic sweeper composes the config of every job of the sweep
in the main process, one after another (``Sweeper.validate_batch_is_legal``), only to
catch a bad value before anything runs; each worker then composes its job again. For
experiment A that is 27 serial compositions while no worker runs. :func:`install`
makes the basic sweeper compose a covering subset instead: the first job, then jobs
chosen so that every config-group choice (``material=plasticine``) of the batch occurs
in one of them. A plain value (``seed=7``, ``t_max=120``) is applied to the first
job's config the way composition applies it (Hydra's own override step: a wrong type
or an unknown key fails alike), so experiment D's 30 seeds x 4 shrink modes compose 4
configs, not 30. A bad value still fails before any run; a combination that fails
only with another value still fails in its own job.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.core_plugins import basic_sweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper

Job = TypeVar("Job", bound=Sequence[str])


def covering(batch: Sequence[Job], composed: Callable[[str], bool] = lambda _: True) -> list[Job]:
    """Jobs of ``batch``, in order: the first, and those that add a ``composed``
    override (default: any) not held by an earlier chosen job."""
    seen: set[str] = set()
    chosen: list[Job] = []
    for overrides in batch:
        if not chosen or any(composed(o) and o not in seen for o in overrides):
            chosen.append(overrides)
            seen.update(overrides)
    return chosen


def is_plain(override: Override, groups: set[str]) -> bool:
    """A plain value change (not a config group, not Hydra's own, not add/delete)."""
    return (
        override.type == OverrideType.CHANGE
        and override.package is None
        and override.key_or_group not in groups
        and not override.key_or_group.startswith("hydra.")
    )


def _check_covering(self: Sweeper, batch: Sequence[Sequence[str]]) -> None:
    if not batch:
        return
    loader = self.hydra_context.config_loader if self.hydra_context else None
    assert loader is not None and self.config is not None
    first = loader.load_sweep_config(master_config=self.config, sweep_overrides=list(batch[0]))
    groups = set(first.hydra.runtime.choices)
    parser = OverridesParser.create(config_loader=loader)
    distinct = list(dict.fromkeys(o for overrides in batch for o in overrides))
    parsed = dict(zip(distinct, parser.parse_overrides(distinct), strict=True))
    plain = {line for line, override in parsed.items() if is_plain(override, groups)}
    Sweeper.validate_batch_is_legal(self, covering(batch, lambda o: o not in plain)[1:])
    ConfigLoaderImpl._apply_overrides_to_config(
        [parsed[line] for line in distinct if line in plain and line not in batch[0]], first
    )


def install() -> None:
    """Make the basic sweeper compose only :func:`covering` jobs up front.

    Hydra's plugin scan (once per process) executes its plugin modules again, which
    defines the class anew: the scan runs first, then the class it left is patched."""
    Plugins.instance()
    sweeper = basic_sweeper.BasicSweeper
    sweeper.validate_batch_is_legal = _check_covering  # type: ignore[method-assign]
