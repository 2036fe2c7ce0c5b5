"""The tactile experiment (the paper's G): press each material a fixed vertical distance
N times and report its resisting force and compliance.

One press: the pin (FSR glued on it) goes above the dough, down to ``depth_m`` below the
moulded dough's top (``dough_height_m`` above the plate), holds, and lifts; the
resisting force is the FSR force over the hold, less the FSR's reading in the air
(tare). Compliance is the paper's ``deflection / force`` with the commanded deflection
``depth_m`` (it includes the arm's own give); stiffness is its inverse. The dough is
re-moulded before every press: on the real rig the operator does it when prompted, in
simulation each press gets a freshly moulded world.

The stiffness maps onto the pin-height law of the rolls, ``z = z_contact - gain * h_S``
(:class:`StiffnessToPress`): ``gain = gain_ref * (k / k_ref) ** exponent`` clipped to
``[gain_min, gain_max]``, with ``k_ref`` the stiffness measured for ``reference``
(Play-Doh, for which the original gain 0.4 was tuned). A stiffer material gets a deeper
command, since the same command presses it less.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dough_framework.errors import ConfigError, HardwareError
from dough_framework.perception.rig import target_center
from dough_framework.robot.arm import MotionTiming
from dough_framework.types import Stroke
from dough_framework.validation import bounded, check_params


def _press_timing() -> MotionTiming:
    return MotionTiming(
        approach_s=1.0, descend_s=2.0, wait_s=1.5, roll_s=0.5, lift_s=1.0, ready_s=1.0
    )


@dataclass
class PressTestParams:
    """How each press is done: ``depth_m`` below the moulded top at ``xy``, held for the
    ``wait_s`` + ``roll_s`` of ``timing`` (the roll has zero length); the first
    ``settle_s`` of the hold (the servos trail their set-points) is skipped before
    averaging; ``tare_s`` of FSR readings in the air before
    each press give its zero."""

    presses: int = bounded(5, ge=1)
    depth_m: float = bounded(0.005, gt=0.0)
    dough_height_m: float = bounded(0.0175, gt=0.0)
    xy: list[float] = bounded(factory=target_center, length=2)
    z_contact: float = 0.06
    settle_s: float = bounded(0.4, ge=0.0)
    tare_s: float = bounded(0.3, gt=0.0)
    timing: MotionTiming = field(default_factory=_press_timing)

    def check(self) -> None:
        """Raise :class:`ConfigError` for a value out of its range (one line)."""
        check_params(self, "tactile.")
        if self.depth_m >= self.dough_height_m:
            raise ConfigError("tactile: depth_m must be less than the dough's height")


@dataclass
class StiffnessToPress:
    """Maps a measured stiffness onto the press gain of the rolls (see module doc)."""

    reference: str = "play_doh"
    gain_ref: float = bounded(0.4, gt=0.0)
    exponent: float = 0.5
    gain_min: float = bounded(0.2, ge=0.0)
    gain_max: float = bounded(0.8, ge=0.0)

    def __post_init__(self) -> None:
        check_params(self, "tactile.")
        if self.gain_min > self.gain_max:
            raise ConfigError(
                f"tactile: gain_min {self.gain_min:g} is above gain_max {self.gain_max:g}"
            )

    def gain(self, stiffness: float, reference_stiffness: float) -> float:
        """The press gain for a material of ``stiffness`` (N/m)."""
        if stiffness <= 0 or reference_stiffness <= 0:
            raise ConfigError("tactile: stiffness must be positive to map it to a press gain")
        raw = self.gain_ref * (stiffness / reference_stiffness) ** self.exponent
        return min(max(raw, self.gain_min), self.gain_max)


@dataclass(frozen=True)
class PressMeasurement:
    """One press: resisting force (N), commanded deflection (m), compliance (m/N) and
    the force trace (s after the press began, N) when the FSR recorded one."""

    material: str
    press: int
    force_n: float
    deflection_m: float
    compliance_m_per_n: float
    trace: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class MaterialSummary:
    """Mean and sample standard deviation over the presses of one material."""

    material: str
    presses: int
    force_n: float
    force_std_n: float
    compliance_m_per_n: float
    compliance_std_m_per_n: float
    stiffness_n_per_m: float
    press_gain: float | None


def press_stroke(params: PressTestParams) -> Stroke:
    """The zero-length stroke that presses ``depth_m`` below the moulded top."""
    x, y = params.xy
    z = params.z_contact + params.dough_height_m - params.depth_m
    return Stroke(kind="roll", start=(x, y, z), end=(x, y, z), yaw=0.0)


def _measurement(
    material: str,
    press: int,
    force_n: float,
    params: PressTestParams,
    trace: tuple[tuple[float, float], ...] = (),
) -> PressMeasurement:
    if not force_n > 0:
        raise HardwareError(
            f"tactile: press {press + 1} on {material} read no force ({force_n:.3f} N); check "
            "that the dough lies at xy and the FSR faces down on the pin"
        )
    return PressMeasurement(
        material, press, force_n, params.depth_m, params.depth_m / force_n, trace
    )


# ------------------------------------------------------------------------- simulated rig
def measure_sim(material: str, params: PressTestParams, seed: int = 0) -> list[PressMeasurement]:
    """``params.presses`` presses on the simulated rig, a freshly moulded dough each."""
    from dough_framework.sim.materials import load_material
    from dough_framework.sim.world import ArmParams, SimWorld

    params.check()
    preset = load_material(material)
    stroke = press_stroke(params)
    out = []
    for press in range(params.presses):
        dough_seq, camera_seq = np.random.SeedSequence([seed, press]).spawn(2)
        world = SimWorld(
            preset, None, np.random.default_rng(dough_seq), np.random.default_rng(camera_seq)
        )
        world.attach_arm(ArmParams(contact_ee_z=params.z_contact, timing=params.timing))
        result = world.execute(stroke)
        if not result.ok:
            raise HardwareError(f"tactile: the simulated press failed: {result.reason}")
        out.append(_measurement(material, press, result.press_force_n or 0.0, params))
    return out


# ------------------------------------------------------------------------- real rig
def hold_window(durations: Sequence[float], labels: Sequence[str]) -> tuple[float, float]:
    """Start and end (s after the stroke began) of the hold at depth: from reaching the
    ``touch`` pose to leaving the last ``roll`` pose."""
    ends = np.cumsum(durations)
    touch = labels.index("touch")
    last_roll = len(labels) - 1 - list(reversed(labels)).index("roll")
    return float(ends[touch]), float(ends[last_roll])


def measure_real(
    material: str,
    params: PressTestParams,
    actuator: Any,
    reader: Any,
    clock: Callable[[], float],
    prompt: Callable[[str, int], None],
) -> list[PressMeasurement]:
    """Presses on the real rig: ``actuator`` (``widowx``) presses, ``reader`` (an
    :class:`~dough_framework.plugins.sensors.tactile_fsr.FsrReader` stamping on
    ``clock``) measures; ``prompt(material, press)`` returns once the dough is
    re-moulded and in place."""
    params.check()
    stroke = press_stroke(params)
    out = []
    for press in range(params.presses):
        prompt(material, press)
        tare = statistics.fmean(r.force_n for r in reader.collect(params.tare_s))
        started = clock()
        actuator.execute(stroke)
        motion = actuator.last_motion
        labels = [w.label for w in motion.waypoints]
        begin, end = hold_window(list(motion.durations_s), labels)
        window = (started + begin + params.settle_s, started + end)
        readings = [r for r in reader.history() if window[0] <= r.stamp <= window[1]]
        if not readings:
            raise HardwareError(
                f"tactile: no FSR reading during the hold of press {press + 1}; is the "
                "board streaming (firmware/fsr_reader)?"
            )
        if any(r.saturated for r in readings):
            raise HardwareError(
                "tactile: the FSR is saturated during the hold; use a smaller R_ref "
                "(sensor.r_ref_ohm) or a smaller depth"
            )
        force = statistics.fmean(r.force_n for r in readings) - tare
        trace = tuple(
            (r.stamp - started, r.force_n - tare)
            for r in reader.history()
            if started <= r.stamp <= started + float(np.sum(motion.durations_s))
        )
        out.append(_measurement(material, press, force, params, trace=trace))
    return out


# ------------------------------------------------------------------------- results
def summarise(
    measurements: dict[str, list[PressMeasurement]], mapping: StiffnessToPress | None
) -> list[MaterialSummary]:
    """Per-material means and spreads, and the press gain each stiffness maps to (None
    without a mapping or when the reference material was not measured)."""
    stiffness = {
        m: 1.0 / statistics.fmean(p.compliance_m_per_n for p in presses)
        for m, presses in measurements.items()
    }
    reference = stiffness.get(mapping.reference) if mapping is not None else None
    out = []
    for material, presses in measurements.items():
        forces = [p.force_n for p in presses]
        compliances = [p.compliance_m_per_n for p in presses]
        gain = None
        if mapping is not None and reference is not None:
            gain = mapping.gain(stiffness[material], reference)
        out.append(
            MaterialSummary(
                material=material,
                presses=len(presses),
                force_n=statistics.fmean(forces),
                force_std_n=statistics.stdev(forces) if len(forces) > 1 else 0.0,
                compliance_m_per_n=statistics.fmean(compliances),
                compliance_std_m_per_n=statistics.stdev(compliances) if len(forces) > 1 else 0.0,
                stiffness_n_per_m=stiffness[material],
                press_gain=gain,
            )
        )
    return out


def markdown_table(summaries: list[MaterialSummary], source: str) -> str:
    """The results as a markdown table (one row per material)."""
    lines = [
        f"Tactile experiment ({source}): resisting force at a fixed press depth.",
        "",
        "| material | presses | force (N) | compliance (mm/N) | stiffness (N/m) | press gain |",
        "|---|---|---|---|---|---|",
    ]
    for s in summaries:
        gain = "-" if s.press_gain is None else f"{s.press_gain:.3f}"
        lines.append(
            f"| {s.material} | {s.presses} | {s.force_n:.3f} +- {s.force_std_n:.3f} | "
            f"{s.compliance_m_per_n * 1000:.3f} +- {s.compliance_std_m_per_n * 1000:.3f} | "
            f"{s.stiffness_n_per_m:.0f} | {gain} |"
        )
    return "\n".join(lines) + "\n"


def report_json(
    summaries: list[MaterialSummary],
    measurements: dict[str, list[PressMeasurement]],
    params: PressTestParams,
    mapping: StiffnessToPress | None,
    source: str,
) -> dict[str, Any]:
    """Everything of the experiment as plain data (traces left out)."""
    return {
        "source": source,
        "params": asdict(params),
        "mapping": None if mapping is None else asdict(mapping),
        "materials": [asdict(s) for s in summaries],
        "presses": [
            {k: v for k, v in asdict(p).items() if k != "trace"}
            for presses in measurements.values()
            for p in presses
        ],
        "overrides": {
            s.material: f"press.gain={s.press_gain:.3f}"
            for s in summaries
            if s.press_gain is not None and math.isfinite(s.press_gain)
        },
    }


def plot_material(
    summary: MaterialSummary, presses: list[PressMeasurement], path: str, source: str
) -> None:
    """One PNG per material: the force of every press (mean and spread), and the force
    traces over each press when the FSR recorded them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    traced = [p for p in presses if p.trace]
    figure = Figure(figsize=(9.0 if traced else 5.0, 3.6), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, 2 if traced else 1, squeeze=False)[0]
    ax = axes[0]
    numbers = [p.press + 1 for p in presses]
    ax.plot(numbers, [p.force_n for p in presses], "o", label="press")
    ax.axhline(summary.force_n, color="k", lw=1, label=f"mean {summary.force_n:.2f} N")
    ax.axhspan(
        summary.force_n - summary.force_std_n,
        summary.force_n + summary.force_std_n,
        color="k",
        alpha=0.1,
    )
    ax.set(xlabel="press", ylabel="resisting force (N)", xticks=numbers, ylim=(0, None))
    ax.set_title(
        f"{summary.material} ({source}): {summary.compliance_m_per_n * 1000:.2f} mm/N, "
        f"{summary.stiffness_n_per_m:.0f} N/m",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    if traced:
        for p in traced:
            t, f = zip(*p.trace, strict=True)
            axes[1].plot(t, f, lw=1, label=f"press {p.press + 1}")
        axes[1].set(xlabel="time in the press (s)", ylabel="FSR force - tare (N)")
        axes[1].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path)
