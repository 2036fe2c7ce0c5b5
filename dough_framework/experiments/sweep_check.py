"""The sweep's up-front config check, on as few jobs as cover every swept value.

Before launching, Hydra's basic sweeper composes the config of every job of the sweep
in the main process, one after another (``Sweeper.validate_batch_is_legal``), only to
catch a bad value before anything runs; each worker then composes its job again. For
experiment A that is 27 serial compositions while no worker runs. :func:`install`
makes the basic sweeper check a covering subset instead: jobs chosen so that every
override (``key=value``) of the batch occurs in one of them, for a grid as many jobs
as its longest value list. A bad value still fails before any run; a combination that
fails only with another value still fails in its own job.
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.plugins.sweeper import Sweeper


def covering(batch: Sequence[Sequence[str]]) -> list[Sequence[str]]:
    """Jobs of ``batch``, in order, that together hold every override of it."""
    seen: set[str] = set()
    chosen = []
    for overrides in batch:
        if not seen.issuperset(overrides):
            chosen.append(overrides)
            seen.update(overrides)
    return chosen


def _check_covering(self: Sweeper, batch: Sequence[Sequence[str]]) -> None:
    Sweeper.validate_batch_is_legal(self, covering(batch))


def install() -> None:
    """Make the basic sweeper compose only :func:`covering` jobs up front."""
    BasicSweeper.validate_batch_is_legal = _check_covering  # type: ignore[method-assign]
