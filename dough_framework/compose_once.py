"""One Hydra composition for a single ``dough run`` instead of two.

``hydra.main`` composes the config twice for a run: ``Hydra.get_mode`` composes it (in
multirun mode, sweep overrides unchecked) only to read ``hydra.mode``, and
``Hydra.run`` composes it again in run mode (with ``hydra.mode=RUN`` added when the
config leaves the mode unset). :func:`install` makes ``get_mode`` compose in run mode
straight away and hand that config to the run's own composition, with the effect of
the added ``hydra.mode=RUN`` applied (the mode set, the override recorded last, as
Hydra records it). Where the run-mode composition fails (a sweep override such as
``seed=0,1``, a group left missing) or the config is a sweep (``hydra.mode:
MULTIRUN``, experiment presets), ``get_mode`` does what Hydra does and nothing is
kept; a sweep composes as before.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hydra._internal.hydra import Hydra
from hydra.types import RunMode
from omegaconf import DictConfig

#: Hydra's own ``get_mode``, called where the run-mode composition does not apply.
_HYDRA_GET_MODE = Hydra.get_mode
#: The override ``_run_app`` adds to a run whose config leaves ``hydra.mode`` unset.
MODE_RUN = "hydra.mode=RUN"


def _serve_once(
    load: Callable[..., DictConfig], config_name: str | None, overrides: list[str], cfg: DictConfig
) -> Callable[..., DictConfig]:
    """``load`` (a config loader's ``load_configuration``), except that the first
    run-mode request for exactly ``config_name`` and ``overrides`` returns ``cfg``."""
    pending = [cfg]

    def load_configuration(*args: Any, **kwargs: Any) -> DictConfig:
        request = (kwargs.get("config_name"), list(kwargs.get("overrides", [])))
        if (
            pending
            and not args
            and kwargs.get("run_mode") == RunMode.RUN
            and kwargs.get("validate_sweep_overrides", True)
            and request == (config_name, overrides)
        ):
            return pending.pop()
        return load(*args, **kwargs)

    return load_configuration


def get_mode(self: Hydra, config_name: str | None, overrides: list[str]) -> Any:
    """``Hydra.get_mode`` that composes in run mode and keeps the config for the run."""
    loader = self.config_loader
    try:
        cfg = loader.load_configuration(
            config_name=config_name, overrides=list(overrides), run_mode=RunMode.RUN
        )
    except Exception:  # a sweep override or a missing group: Hydra's way
        return _HYDRA_GET_MODE(self, config_name, overrides)
    mode = cfg.hydra.mode
    if mode == RunMode.MULTIRUN:
        return mode
    expected = list(overrides)
    if mode is None:  # what composing again with MODE_RUN appended would give
        cfg.hydra.mode = RunMode.RUN
        cfg.hydra.overrides.hydra.append(MODE_RUN)
        expected.append(MODE_RUN)
    loader.load_configuration = _serve_once(  # type: ignore[method-assign]
        loader.load_configuration, config_name, expected, cfg
    )
    return mode


def install() -> None:
    """Make Hydra's ``get_mode`` compose once for a run (:func:`get_mode`)."""
    Hydra.get_mode = get_mode  # type: ignore[method-assign]
