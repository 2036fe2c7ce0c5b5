"""A sweep job's config, composed once per worker process for each set of group choices.

Hydra's joblib launcher has every job compose its whole config again in its worker
(``load_sweep_config``, about 0.35-0.45 s of the 2-3 s a simulated run costs): for
experiment D's 30 seeds x 4 shrink modes, 120 compositions of 4 distinct configs.
:func:`install` gives the launcher a config loader (:class:`JobConfigs`) that keeps,
per worker process and sweep, the first composed config of each combination of the
jobs' other overrides and hands later jobs a copy of it with their plain values
(``seed=7``: not a config group, not Hydra's own, a single int, float, string or bool)
applied by Hydra's own override step, their override list and ``override_dirname``
set as composition sets them. A job whose plain key is also the key (or a parent or
child) of another of its overrides, or appears twice, composes in full, as does every
job in a sweep whose plain values are lists or dicts. ``tests/test_sweep_cache.py``
compares the configs with Hydra's own compositions.
"""

from __future__ import annotations

import copy
import itertools
import os
from dataclasses import dataclass, field
from typing import Any

from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
from hydra.core.config_loader import ConfigLoader
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, ValueType
from hydra.core.plugins import Plugins
from hydra.types import HydraContext
from omegaconf import DictConfig, OmegaConf, open_dict

from dough_framework.experiments.sweep_check import is_plain

#: A job's fixed override lines and the keys of its plain values.
Key = tuple[tuple[str, ...], tuple[str, ...]]


@dataclass
class _Cache:
    """Per process: the sweep it serves, that sweep's config groups and the first
    composed config of each :data:`Key`."""

    sweep: str = ""
    groups: set[str] | None = None
    configs: dict[Key, DictConfig] = field(default_factory=dict)


_CACHE = _Cache()
_SWEEPS = itertools.count()


def _related(a: str, b: str) -> bool:
    """Whether config keys ``a`` and ``b`` are the same or one holds the other."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _split(overrides: list[Override], groups: set[str]) -> tuple[Key, list[Override]] | None:
    """The job's :data:`Key` and its plain value overrides, or None when the job must
    compose in full."""
    single = [
        is_plain(o, groups)
        and o.value_type == ValueType.ELEMENT
        and isinstance(o.value(), (int, float, str, bool))
        for o in overrides
    ]
    plain = [o for o, p in zip(overrides, single, strict=True) if p]
    fixed = [o for o, p in zip(overrides, single, strict=True) if not p]
    keys = [o.key_or_group for o in plain]
    if len(set(keys)) < len(keys) or any(_related(k, o.key_or_group) for k in keys for o in fixed):
        return None
    return (tuple(str(o.input_line) for o in fixed), tuple(keys)), plain


class JobConfigs(ConfigLoader):
    """A config loader whose :meth:`load_sweep_config` reuses this process's earlier
    compositions of the same sweep (``sweep``: an id of the launch); everything else is
    ``loader``'s."""

    def __init__(self, loader: ConfigLoader, sweep: str) -> None:
        self.loader = loader
        self.sweep = sweep

    def load_sweep_config(
        self, master_config: DictConfig, sweep_overrides: list[str]
    ) -> DictConfig:
        if _CACHE.sweep != self.sweep:
            _CACHE.sweep, _CACHE.groups, _CACHE.configs = self.sweep, None, {}
        master = OmegaConf.to_container(master_config.hydra.overrides.hydra)  # unresolved
        assert isinstance(master, list)
        lines = [str(line) for line in master] + list(sweep_overrides)
        parsed = OverridesParser.create(config_loader=self.loader).parse_overrides(lines)
        split = None if _CACHE.groups is None else _split(parsed, _CACHE.groups)
        base = None if split is None else _CACHE.configs.get(split[0])
        if base is None:
            cfg = self.loader.load_sweep_config(master_config, list(sweep_overrides))
            if _CACHE.groups is None:
                _CACHE.groups = set(cfg.hydra.runtime.choices)
                split = _split(parsed, _CACHE.groups)
            if split is not None:
                _CACHE.configs[split[0]] = copy.deepcopy(cfg)
            return cfg
        assert split is not None
        cfg = copy.deepcopy(base)
        ConfigLoaderImpl._apply_overrides_to_config(split[1], cfg)
        app = [o for o in parsed if not o.is_hydra_override()]
        dirname = cfg.hydra.job.config.override_dirname
        with open_dict(cfg.hydra):
            cfg.hydra.overrides.task = [o.input_line for o in app]
            cfg.hydra.job.override_dirname = get_overrides_dirname(
                overrides=app,
                kv_sep=dirname.kv_sep,
                item_sep=dirname.item_sep,
                exclude_keys=dirname.exclude_keys,
            )
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg

    # everything else is the wrapped loader's
    def load_configuration(self, *args: Any, **kwargs: Any) -> DictConfig:
        return self.loader.load_configuration(*args, **kwargs)

    def get_search_path(self) -> Any:
        return self.loader.get_search_path()

    def get_sources(self) -> Any:
        return self.loader.get_sources()

    def list_groups(self, parent_name: str) -> Any:
        return self.loader.list_groups(parent_name)

    def get_group_options(self, *args: Any, **kwargs: Any) -> Any:
        return self.loader.get_group_options(*args, **kwargs)

    def compute_defaults_list(self, *args: Any, **kwargs: Any) -> Any:
        return self.loader.compute_defaults_list(*args, **kwargs)


def install() -> None:
    """Give Hydra's joblib launcher a :class:`JobConfigs` loader for each launch (after
    Hydra's plugin scan, which defines the launcher's class anew)."""
    Plugins.instance()
    from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher

    setup = JoblibLauncher.setup
    if getattr(setup, "caches_job_configs", False):
        return

    def cached_setup(self: Any, *, hydra_context: HydraContext, **kwargs: Any) -> None:
        sweep = f"{os.getpid()}-{next(_SWEEPS)}"
        loader = JobConfigs(hydra_context.config_loader, sweep)
        setup(self, hydra_context=HydraContext(loader, hydra_context.callbacks), **kwargs)

    cached_setup.caches_job_configs = True  # type: ignore[attr-defined]
    JoblibLauncher.setup = cached_setup
