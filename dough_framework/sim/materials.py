"""Material presets of the simulated dough (``conf/material/<name>.yaml``).

:class:`MaterialParams` is the structured schema the Hydra app stores as
``material/base``; every preset YAML starts with ``defaults: [base, _self_]``. The
physics reads only these fields, so a new material is one YAML file. ``fit`` records
how well ``dough calibrate`` matched the real exp01 logs (it rewrites the YAML).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

import dough_framework.conf
from dough_framework.errors import ConfigError
from dough_framework.validation import check_params

#: The folder of the shipped presets (the package ``dough_framework.conf`` is ``conf/``).
MATERIAL_DIR = Path(dough_framework.conf.__file__).resolve().parent / "material"


@dataclass
class MaterialFit:
    """How a preset was calibrated: which fields were fitted to which logs, the fit
    errors (root mean square over every roll of every fitted run, of the mean curves
    and, ``sd_rmse``, of the run-to-run spread curves per quantity; for materials whose
    runs stop early also the mean absolute error of the rolls before the stop and of
    the final IoU, and of the median rolls and the share of runs lasting 5 or more),
    the objective and the evaluations."""

    fitted: list[str] = field(default_factory=list)
    data: str = ""
    iou_rmse: float | None = None
    max_height_rmse_mm: float | None = None
    height_at_s_rmse_mm: float | None = None
    sd_rmse: dict[str, float] = field(default_factory=dict)
    objective: float | None = None
    rolls_error: float | None = None
    median_rolls_error: float | None = None
    long_runs_error: float | None = None
    final_iou_error: float | None = None
    evaluations: int = 0


@dataclass
class MaterialParams:
    """What the height-field physics needs to know about one material.

    Stresses are effective (rolling) values fitted to the real logs, not rheometer data.
    """

    name: str = "play_doh"
    #: BGR albedo of the top face under the rig's light (median of the real captures).
    color_bgr: list[float] = field(default_factory=lambda: [51.0, 79.0, 16.0])
    #: Effective flow pressure (Pa) resisting the pin per unit contact area.
    flow_stress_pa: float = 30.0e3
    #: While rolling, the dough resists this many times more than under the slow press
    #: at S (a viscoplastic dough is stiffer at the higher strain rate of a roll).
    rolling_stress_factor: float = 1.0
    #: Once the pin has passed over the material (every stroke after the first one that
    #: touched it), every stress (press and roll) is this many times higher: a moulded
    #: kinetic sand is loose, a rolled one compacted (1: no change).
    compaction_factor: float = 1.0
    #: While rolling, the pin sinks at most this much per unit of travel: the dough
    #: flows away at a finite rate, so a pin leaving the dough glides off its edge.
    sink_slope: float = 0.1
    #: Roll speed (m/s) at which ``rolling_stress_factor`` and ``sink_slope`` hold (the
    #: original rig rolls 50 mm in its fixed 2.5 s). At speed v the rolling stress is
    #: ``rolling_stress_factor (v / v_ref)^rate_exponent`` times the flow stress (a
    #: Herschel-Bulkley paste is stiffer when rolled faster) and, for n > 0, the pin sinks
    #: at most ``sink_slope v_ref`` per second, i.e. ``sink_slope v_ref / v`` per unit of
    #: travel (the dough flows away at a rate).
    reference_speed_m_s: float = 0.02
    #: Flow index n of the rate dependence (0: rate-independent).
    rate_exponent: float = 0.0
    #: Slopes steeper than this angle (8-neighbour pairs) flow downhill.
    relax_angle_deg: float = 75.0
    #: Extra step height (m) the material holds regardless of the angle (cohesion).
    cohesion_m: float = 0.0
    #: A granular material avalanches: after each stroke its moved slopes settle at
    #: once (:func:`~dough_framework.sim.relax.settle`); a dough creeps down to the angle
    #: by gentle sweeps (:func:`~dough_framework.sim.relax.relax`).
    granular: bool = False
    #: Fraction of the material displaced under the pin that is pushed just ahead of it.
    bow_wave: float = 0.3
    #: Fraction of the thickness lost in a pass that springs back when the pin lifts.
    spring_back: float = 0.02
    #: A layer already thinner than this (m) that the pin passes over again and leaves
    #: thinner than it tears: it pulls back to the crack's edges (0 = never).
    crack_thickness_m: float = 0.0
    #: When material sticks to the pin, a layer under the pin's path thinner than this
    #: (m) that is all that joins two large parts of the material fails in tension
    #: and the parts separate instead (a weakly cohesive sand; 0 = never;
    #: :meth:`~dough_framework.sim.dough.DoughPhysics.roll`).
    split_thickness_m: float = 0.0
    #: Probability that some material sticks to the pin in a pass and drops elsewhere
    #: (from the pin's second pass on: the first one only coats the clean pin).
    stick_probability: float = 0.0
    #: Fraction of the volume displaced in a pass that sticks when it does.
    stick_fraction: float = 0.0
    #: Run-to-run variation of the material (one batch is stiffer or more rate-
    #: dependent than the next): the relative 1-sigma of ``flow_stress_pa`` (and so of
    #: every stress derived from it), drawn apart, of ``rate_exponent`` and, for a
    #: material that cracks, of ``crack_thickness_m`` (a drier or looser sand cracks in
    #: thicker layers); each run draws its own from the seed (:meth:`drawn`). 0: every
    #: run gets the preset.
    spread: float = 0.0
    #: Fraction of the volume squeezed from under a rolling pin that leaves backward
    #: (the exit side of a free-rolling pin extrudes against the rolling direction): it
    #: pushes the rolled strip back and thickens the dough behind S, lane by lane
    #: (:mod:`dough_framework.sim.dough`). 0: all of it goes ahead.
    back_flow: float = 0.0
    #: How far (m) behind the rolled strip's rear the backward flow spreads into the
    #: dough (the extrusion length of the shove; the dough beyond stays as it was).
    back_reach_m: float = 0.06
    #: Height (m) of the cylinder this material is moulded into at the start of a
    #: simulated run (``sensor.dough.height_m`` overrides it): 16.8 mm is the paper's
    #: 1.6 cm cylinder; the presets set what exp01's first rows measured.
    moulded_height_m: float = 0.0168
    #: Density (kg/m^3): the weight that alone holds the dough on the plate when the
    #: pin's end face pushes it sideways (Side-Shrink).
    density_kg_m3: float = 1400.0
    #: Coulomb friction between the material and the plate, or None: the plate holds
    #: the dough (the doughs' presets set a prior of 0.5: the rig's friction was never
    #: measured). Pushed along
    #: the pin's axis, a cohesive body slides as a whole once bulldozing the column
    #: ahead of the end face costs more than ``plate_friction * weight``
    #: (:mod:`dough_framework.sim.slide`; a granular material never slides).
    plate_friction: float | None = None
    fit: MaterialFit = field(default_factory=MaterialFit)

    def __post_init__(self) -> None:
        check_params(self, "material.")
        checks = (
            ("flow_stress_pa", self.flow_stress_pa > 0, "> 0"),
            ("rolling_stress_factor", self.rolling_stress_factor >= 1, ">= 1"),
            ("compaction_factor", self.compaction_factor >= 1, ">= 1"),
            ("sink_slope", self.sink_slope > 0, "> 0"),
            ("reference_speed_m_s", self.reference_speed_m_s > 0, "> 0"),
            ("rate_exponent", 0 <= self.rate_exponent <= 1, "in [0, 1]"),
            ("relax_angle_deg", 0 < self.relax_angle_deg < 90, "in (0, 90)"),
            ("cohesion_m", self.cohesion_m >= 0, ">= 0"),
            ("bow_wave", 0 <= self.bow_wave < 1, "in [0, 1)"),
            ("spring_back", 0 <= self.spring_back < 1, "in [0, 1)"),
            ("crack_thickness_m", self.crack_thickness_m >= 0, ">= 0"),
            ("split_thickness_m", self.split_thickness_m >= 0, ">= 0"),
            ("stick_probability", 0 <= self.stick_probability <= 1, "in [0, 1]"),
            ("stick_fraction", 0 <= self.stick_fraction <= 0.5, "in [0, 0.5]"),
            ("back_flow", 0 <= self.back_flow < 1, "in [0, 1)"),
            ("back_reach_m", self.back_reach_m > 0, "> 0"),
            ("moulded_height_m", self.moulded_height_m > 0, "> 0"),
            ("density_kg_m3", 0 < self.density_kg_m3 < math.inf, "finite and > 0"),
            (
                "plate_friction",
                self.plate_friction is None or self.plate_friction >= 0,
                ">= 0 or null",
            ),
            ("spread", math.isfinite(self.spread) and self.spread >= 0, "finite and >= 0"),
        )
        for key, ok, rule in checks:
            if not ok:
                raise ConfigError(
                    f"material {self.name!r}: {key} = {getattr(self, key)!r} must be {rule}"
                )
        if len(self.color_bgr) != 3:
            raise ConfigError(f"material {self.name!r}: color_bgr needs 3 values (B, G, R)")

    def drawn(self, rng: np.random.Generator) -> MaterialParams:
        """This run's material: ``flow_stress_pa``, ``rate_exponent`` and (when it is
        not 0) ``crack_thickness_m`` each times an independent log-normal factor of
        mean 1 and relative 1-sigma ``spread`` (the rate exponent capped at 1); the
        preset itself when ``spread`` is 0. The crack factor is drawn after the other
        two, so a material that never cracks draws exactly what it drew without it."""
        if self.spread == 0.0:
            return self
        sigma = math.sqrt(math.log1p(self.spread**2))
        stress, rate = np.exp(sigma * rng.standard_normal(2) - sigma**2 / 2).tolist()
        crack = self.crack_thickness_m
        if crack > 0.0:
            crack *= math.exp(sigma * rng.standard_normal() - sigma**2 / 2)
        return dataclasses.replace(
            self,
            flow_stress_pa=self.flow_stress_pa * stress,
            rate_exponent=min(self.rate_exponent * rate, 1.0),
            crack_thickness_m=crack,
        )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> MaterialParams:
        """Build from a config section (``ctx.config["material"]``); unknown keys raise."""
        data = {k: v for k, v in dict(values).items() if k != "defaults"}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(
                f"material has no parameter {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        fit = data.pop("fit", None) or {}
        fit_known = {f.name for f in dataclasses.fields(MaterialFit)}
        if set(fit) - fit_known:
            raise ConfigError(
                f"material fit has no field {', '.join(sorted(set(fit) - fit_known))}; "
                f"known: {', '.join(sorted(fit_known))}"
            )
        color = data.get("color_bgr", [51.0, 79.0, 16.0])
        try:
            if isinstance(color, (str, bool)):
                raise TypeError
            data["color_bgr"] = [float(c) for c in color]
        except (TypeError, ValueError):
            raise ConfigError(
                f"material color_bgr = {color!r} is not a list of 3 numbers (B, G, R)"
            ) from None
        hints = typing.get_type_hints(cls)
        for key, value in data.items():
            hint = hints.get(key)
            if hint is bool and not isinstance(value, bool):
                raise ConfigError(f"material {key} = {value!r} is not true or false")
            if hint is float or (hint == float | None and value is not None):
                try:
                    if isinstance(value, bool):  # float(True) would be 1.0
                        raise TypeError
                    data[key] = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(f"material {key} = {value!r} is not a number") from None
        return cls(**data, fit=MaterialFit(**dict(fit)))


def material_names() -> list[str]:
    """Names of the shipped presets."""
    return sorted(p.stem for p in MATERIAL_DIR.glob("*.yaml"))


def load_material(name: str) -> MaterialParams:
    """Read a shipped preset by name (outside Hydra: tests, benches, calibration)."""
    path = MATERIAL_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(
            f"unknown material {name!r}; available: {', '.join(material_names()) or '(none)'}"
        )
    data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    assert isinstance(data, dict)
    return MaterialParams.from_mapping({str(k): v for k, v in data.items()})


def material_yaml(params: MaterialParams, header: str) -> str:
    """The preset file for ``params``: ``header`` as comment lines, the defaults list
    that extends ``material/base``, then every field."""
    comments = "".join(f"# {line}\n".replace("# \n", "#\n") for line in header.splitlines())
    body = OmegaConf.to_yaml(OmegaConf.create(dataclasses.asdict(params)))
    return f"{comments}defaults:\n  - base\n  - _self_\n\n{body}"
