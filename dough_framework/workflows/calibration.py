"""Fit material parameters of the simulated dough to the real exp01 logs.

The real logs (experiments A and B: T4.0, end point Target, shrink disabled, 300 s)
give, per material and start method, three trajectories per run: the paper's pixel
IoU, the max height and the height at S at every iteration. Over the runs that reached
an iteration they have a mean and a spread (the sample standard deviation, the
estimate of the run-to-run sigma, for 2 or more runs). The simulator runs the same
conditions through the kernel (``sensor=sim actuator=sim`` with the real perception
and policies) and is scored by the root mean square differences of the mean curves
and of the spread curves over the iterations both have, all start methods pooled:

    J =   iou_rmse / 0.03 + max_height_rmse_mm / 1.5 + height_at_s_rmse_mm / 1.5
        + iou_sd_rmse / 0.03 + max_height_sd_rmse_mm / 1.5 + height_at_s_sd_rmse_mm / 1.5

(0.03 IoU and 1.5 mm are the run-to-run spread of the real N = 3 runs, so every term
counts in units of what three real runs can tell apart; an N = 3 estimate of a sigma is
itself uncertain by about half of it, the same order.) For materials whose real runs
stopped early (kinetic sand: the sand broke apart after 2-16 rolls) each iteration's
difference is weighted by the number of real runs that reached it (one long run alone
does not dominate the tail), and J also counts the break-up:

    + |mean rolls - real| / 4 + |mean final IoU - real| / 0.03
    + |median rolls - real| / 1 + |share of runs lasting >= 5 rolls - real| / 0.2

(the first two averaged over the start methods; the distribution terms pooled over
all runs of all start methods, scaled by issue 12's bounds: the mean of 9 real runs is
dominated by the one that lasted 16 rolls, the median and the share of long runs are
not). A bounded Nelder-Mead search over 3-4 fields per material
(:data:`FIT_FIELDS`) minimises J; ``spread`` (the material's run-to-run variation) is
fitted on its own with the other fields fixed, over more seeds (:data:`SPREAD_FIELDS`).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from scipy.optimize import minimize

from dough_framework.errors import ConfigError
from dough_framework.recording.csv_log import read_logs
from dough_framework.sim.materials import MaterialParams
from dough_framework.types import FloatArray

START_METHODS: tuple[str, ...] = ("centroid_2d", "centroid_3d", "highest_point")

#: The fields fitted per material, their bounds, and which are searched in log space.
FIT_FIELDS: dict[str, tuple[str, ...]] = {
    "play_doh": ("flow_stress_pa", "sink_slope", "bow_wave", "back_flow", "back_reach_m"),
    "plasticine": (
        "flow_stress_pa",
        "rolling_stress_factor",
        "sink_slope",
        "bow_wave",
        "back_flow",
        "back_reach_m",
    ),
    "kinetic_sand": ("crack_thickness_m", "stick_probability", "rolling_stress_factor"),
}
BOUNDS: dict[str, tuple[float, float]] = {
    "flow_stress_pa": (0.5e3, 100.0e3),
    "rolling_stress_factor": (1.0, 8.0),
    "compaction_factor": (1.0, 16.0),
    "sink_slope": (0.02, 0.6),
    "bow_wave": (0.1, 0.8),
    "back_flow": (0.0, 0.6),
    "back_reach_m": (0.005, 0.12),
    "spring_back": (0.0, 0.2),
    "crack_thickness_m": (0.0005, 0.02),
    "split_thickness_m": (0.002, 0.02),
    "stick_probability": (0.0, 1.0),
    "stick_fraction": (0.02, 0.5),
    "spread": (0.0, 0.6),
}
LOG_SCALE = frozenset({"flow_stress_pa"})
#: Fitted on their own, over more seeds, after :data:`FIT_FIELDS` (``--fields spread``).
SPREAD_FIELDS: tuple[str, ...] = ("spread",)

IOU_SCALE = 0.03
HEIGHT_SCALE_MM = 1.5
ROLLS_SCALE = 4.0
#: The break-up distribution (runs of all start methods pooled): the scale of the median
#: rolls before the stop, the length of a long run and the scale of the share of them.
MEDIAN_ROLLS_SCALE = 1.0
LONG_RUN_ROLLS = 5
LONG_RUNS_SCALE = 0.2
#: The trajectories compared, and the scale of each one's terms.
QUANTITIES: dict[str, float] = {
    "iou": IOU_SCALE,
    "max_height_mm": HEIGHT_SCALE_MM,
    "height_at_s_mm": HEIGHT_SCALE_MM,
}


@dataclass(frozen=True)
class Run:
    """One run's trajectories: pixel IoU, max height and height at S (mm) per
    iteration (NaN where a run logged none)."""

    iou: FloatArray
    max_height_mm: FloatArray
    height_at_s_mm: FloatArray


@dataclass(frozen=True)
class Curves:
    """Per iteration, over the runs that reached it: the mean (``mean[q]``) and the
    sample standard deviation (``sd[q]``, NaN below 2 runs) of every quantity of
    :data:`QUANTITIES`; the number of runs that reached each iteration; each run's
    number of rolls (``rolls_each``; their mean: ``rolls``); each run's own last IoU and
    last max height (``final_ious``, ``final_max_heights_mm``: the mean curve's last
    point holds only the longest runs), and from them the final IoU's mean and
    population std and the mean final max height. ``final_iou_sample_std`` is that
    spread with Bessel's correction: compare it, not the population std, between a sim
    and a real set of different sizes (the square of a population std of 3 runs
    averages 2/3 of the variance, of 30 runs 29/30)."""

    mean: dict[str, FloatArray]
    sd: dict[str, FloatArray]
    runs: FloatArray
    rolls_each: tuple[int, ...]
    final_ious: tuple[float, ...]
    final_max_heights_mm: tuple[float, ...]

    @property
    def final_iou(self) -> float:
        return float(np.mean(self.final_ious))

    @property
    def final_iou_std(self) -> float:
        return float(np.std(self.final_ious))

    @property
    def final_max_height_mm(self) -> float:
        return float(np.mean(self.final_max_heights_mm)) if self.final_max_heights_mm else math.nan

    @property
    def rolls(self) -> float:
        return float(np.mean(self.rolls_each))

    @property
    def final_iou_sample_std(self) -> float:
        n = len(self.rolls_each)
        return self.final_iou_std * math.sqrt(n / (n - 1)) if n > 1 else math.nan

    @property
    def iou(self) -> FloatArray:
        return self.mean["iou"]

    @property
    def max_height_mm(self) -> FloatArray:
        return self.mean["max_height_mm"]


@dataclass(frozen=True)
class FitError:
    """How far the simulated curves lie from the real ones: RMSE of the mean curves
    and of the spread curves per quantity (``rmse[q]``, ``sd_rmse[q]``), and for runs
    that stop early ``rolls_error`` and ``final_iou_error`` (mean absolute differences
    over the start methods) and, all runs pooled, ``median_rolls_error`` and
    ``long_runs_error`` (the share of runs lasting ``LONG_RUN_ROLLS`` or more)."""

    rmse: dict[str, float]
    sd_rmse: dict[str, float]
    rolls_error: float
    final_iou_error: float
    median_rolls_error: float
    long_runs_error: float
    objective: float

    @property
    def iou_rmse(self) -> float:
        return self.rmse["iou"]

    @property
    def max_height_rmse_mm(self) -> float:
        return self.rmse["max_height_mm"]


def _rms(diffs: list[FloatArray], weights: list[FloatArray]) -> float:
    d, w = np.concatenate(diffs), np.concatenate(weights)
    ok = np.isfinite(d)
    return float(np.sqrt(np.sum(w[ok] * d[ok] ** 2) / np.sum(w[ok]))) if ok.any() else 0.0


def _mean_curves(series: Sequence[Run]) -> Curves:
    """Mean and spread over runs at every iteration that at least one run reached."""
    n = max(len(run.iou) for run in series)
    mean: dict[str, FloatArray] = {}
    sd: dict[str, FloatArray] = {}
    for q in QUANTITIES:
        table = np.full((len(series), n), np.nan)
        for k, run in enumerate(series):
            values = getattr(run, q)
            table[k, : len(values)] = values
        count = np.sum(np.isfinite(table), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean[q] = np.nansum(table, axis=0) / np.where(count > 0, count, np.nan)
            centred = np.where(np.isfinite(table), table - mean[q], 0.0)
            sd[q] = np.sqrt(np.sum(centred**2, axis=0) / np.where(count > 1, count - 1, np.nan))
    finals = tuple(float(run.iou[-1]) for run in series)
    heights = [run.max_height_mm[np.isfinite(run.max_height_mm)] for run in series]
    lasts = tuple(float(h[-1]) for h in heights if h.size)
    runs = np.array([sum(len(run.iou) > i for run in series) for i in range(n)], dtype=np.float64)
    each = tuple(len(run.iou) - 1 for run in series)
    return Curves(mean, sd, runs, each, finals, lasts)


def welch_test(sim: Sequence[float], real: Sequence[float]) -> tuple[float, float] | None:
    """Welch's t statistic of the mean difference sim - real and its two-sided p-value
    (unequal variances and sizes: 3 real runs against 10-30 simulated ones); None where
    a side has fewer than 2 values or neither varies. A p-value near 1 says the real
    runs cannot tell the two means apart; a small one, that the difference is real."""
    if len(sim) < 2 or len(real) < 2 or (np.ptp(sim) == 0 and np.ptp(real) == 0):
        return None
    result = stats.ttest_ind(sim, real, equal_var=False)
    return float(result.statistic), float(result.pvalue)


def real_curves(logs_dir: Path, material: str) -> dict[str, Curves]:
    """The real curves of ``material`` per start method (exp01 layout)."""
    logs = [
        log
        for log in read_logs(logs_dir)
        if log.material == material and log.end_method == "target" and log.shrink == "disabled"
    ]
    out: dict[str, Curves] = {}
    for start in START_METHODS:
        runs = [
            Run(log.iou, log.max_height_m * 1e3, log.height_at_s_m * 1e3)
            for log in logs
            if log.start_method == start
        ]
        if runs:
            out[start] = _mean_curves(runs)
    if not out:
        raise ConfigError(f"no exp01 logs of material {material!r} in {logs_dir}")
    return out


def break_up(curves: dict[str, Curves]) -> tuple[float, float]:
    """The median rolls before the stop and the share of runs lasting at least
    :data:`LONG_RUN_ROLLS`, over the runs of every start method."""
    rolls = np.concatenate([c.rolls_each for c in curves.values()])
    return float(np.median(rolls)), float(np.mean(rolls >= LONG_RUN_ROLLS))


def fit_error(real: dict[str, Curves], sim: dict[str, Curves], use_rolls: bool) -> FitError:
    """RMSE of the mean and of the spread curves over the iterations both have, start
    methods pooled; with ``use_rolls`` (runs that stop early) weighted by the real runs
    per iteration and with the break-up terms in the objective."""
    d_mean: dict[str, list[FloatArray]] = {q: [] for q in QUANTITIES}
    d_sd: dict[str, list[FloatArray]] = {q: [] for q in QUANTITIES}
    weights: list[FloatArray] = []
    d_rolls: list[float] = []
    d_final: list[float] = []
    for start, r in real.items():
        s = sim[start]
        n = min(len(r.iou), len(s.iou))
        for q in QUANTITIES:
            d_mean[q].append(s.mean[q][:n] - r.mean[q][:n])
            d_sd[q].append(s.sd[q][:n] - r.sd[q][:n])
        weights.append(r.runs[:n] if use_rolls else np.ones(n))
        d_rolls.append(s.rolls - r.rolls)
        d_final.append(s.final_iou - r.final_iou)
    rmse = {q: _rms(d_mean[q], weights) for q in QUANTITIES}
    sd_rmse = {q: _rms(d_sd[q], weights) for q in QUANTITIES}
    rolls_err = float(np.mean(np.abs(d_rolls)))
    final_err = float(np.mean(np.abs(d_final)))
    (r_median, r_long), (s_median, s_long) = break_up(real), break_up({k: sim[k] for k in real})
    median_err, long_err = abs(s_median - r_median), abs(s_long - r_long)
    objective = sum((rmse[q] + sd_rmse[q]) / scale for q, scale in QUANTITIES.items())
    if use_rolls:
        objective += rolls_err / ROLLS_SCALE + final_err / IOU_SCALE
        objective += median_err / MEDIAN_ROLLS_SCALE + long_err / LONG_RUNS_SCALE
    return FitError(rmse, sd_rmse, rolls_err, final_err, median_err, long_err, objective)


def describe(err: FitError) -> str:
    """The fit error in one line (mean RMSE / spread RMSE per quantity)."""
    parts = [f"{q} {err.rmse[q]:.3g}/{err.sd_rmse[q]:.3g}" for q in QUANTITIES]
    return (
        f"rmse mean/sd: {', '.join(parts)}; rolls off by {err.rolls_error:.1f} (median "
        f"{err.median_rolls_error:.1f}, share >= {LONG_RUN_ROLLS} {err.long_runs_error:.2f}), "
        f"final IoU off by {err.final_iou_error:.3f}; J {err.objective:.3f}"
    )


# ---------------------------------------------------------------------- simulation
#: The exp01 condition of a start method (what the real logs of experiments A/B ran).
EXP01 = ("end_point=target", "shrink=disabled", "target=t4_0")

#: Conditions of the paper outside exp01, for validation (Play-Doh, Highest-Point):
#: experiment E (target sizes: smaller targets gain IoU faster; best run above 0.90)
#: and C (end point Current beats Target at T4.5, especially late).
VALIDATION: dict[str, tuple[str, ...]] = {
    "E T3.5": ("start_point=highest_point", "end_point=target", "shrink=disabled", "target=t3_5"),
    "E T4.0": ("start_point=highest_point", "end_point=target", "shrink=disabled", "target=t4_0"),
    "E T4.5": ("start_point=highest_point", "end_point=target", "shrink=disabled", "target=t4_5"),
    "C current T4.5": (
        "start_point=highest_point",
        "end_point=current",
        "shrink=disabled",
        "target=t4_5",
    ),
}


def run_overrides(
    material: str, condition: Sequence[str], seed: int, max_rolls: int | None = None
) -> list[str]:
    """The config overrides of one calibration run: ``condition`` on the simulated rig,
    without observers."""
    overrides = [
        f"material={material}",
        *condition,
        "sensor=sim",
        "actuator=sim",
        "observers=[]",
        f"seed={seed}",
    ]
    return overrides if max_rolls is None else [*overrides, f"max_rolls={max_rolls}"]


def _episode(job: tuple[dict[str, Any], tuple[str, ...], int, int | None]) -> Run:
    """One closed-loop run through the kernel: its trajectories as the CSV log has
    them (the paper's pixel IoU, like the real logs)."""
    from dough_framework.app import compose_config
    from dough_framework.kernel import run_episode
    from dough_framework.plugin_manager import build_plugin_manager

    material, condition, seed, max_rolls = job
    pm = _plugin_manager(build_plugin_manager)
    config = compose_config(run_overrides(material["name"], condition, seed, max_rolls), pm)
    config["material"] = material
    with tempfile.TemporaryDirectory(prefix="dough-calibrate-") as out:
        result = run_episode(config, Path(out), pm)
    rows = [(r.metrics, r.height_at_s) for r in result.records if r.metrics is not None]
    return Run(
        np.array([m.iou_px for m, _ in rows]),
        np.array([m.max_height * 1e3 for m, _ in rows]),
        np.array([np.nan if h is None else h * 1e3 for _, h in rows]),
    )


_PM: Any = None


def _plugin_manager(build: Callable[[], Any]) -> Any:
    """One plugin manager per process (building it loads every plugin)."""
    global _PM
    if _PM is None:
        _PM = build()
    return _PM


class Simulator:
    """Runs the exp01 conditions of one material in the simulator; ``overrides`` (run
    config overrides, e.g. ``sensor.dough.offset_sigma_m=0.004``) change the simulated
    rig of every run."""

    def __init__(
        self,
        seeds: Sequence[int],
        max_rolls: int | None,
        jobs: int = 1,
        overrides: Sequence[str] = (),
    ) -> None:
        self.seeds = list(seeds)
        self.max_rolls = max_rolls
        self.jobs = jobs
        self.overrides = tuple(overrides)
        self._pool = ProcessPoolExecutor(jobs) if jobs > 1 else None

    def curves(self, material: MaterialParams, starts: Sequence[str]) -> dict[str, Curves]:
        """The exp01 condition of every start method."""
        return self.conditions(material, {s: (f"start_point={s}", *EXP01) for s in starts})

    def conditions(
        self, material: MaterialParams, conditions: dict[str, tuple[str, ...]]
    ) -> dict[str, Curves]:
        """Mean curves over the seeds of each condition (label -> config overrides)."""
        data = dataclasses.asdict(material)
        jobs = [
            (data, (*overrides, *self.overrides), seed, self.max_rolls)
            for overrides in conditions.values()
            for seed in self.seeds
        ]
        runs = list(self._pool.map(_episode, jobs)) if self._pool else [_episode(j) for j in jobs]
        per = len(self.seeds)
        return {
            label: _mean_curves(runs[k * per : (k + 1) * per]) for k, label in enumerate(conditions)
        }

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()


# ---------------------------------------------------------------------- the fit
def _to_unit(name: str, value: float) -> float:
    lo, hi = BOUNDS[name]
    if name in LOG_SCALE:
        return (math.log(value) - math.log(lo)) / (math.log(hi) - math.log(lo))
    return (value - lo) / (hi - lo)


def _from_unit(name: str, u: float) -> float:
    lo, hi = BOUNDS[name]
    u = min(max(u, 0.0), 1.0)
    if name in LOG_SCALE:
        return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
    return lo + u * (hi - lo)


@dataclass
class FitResult:
    """The fitted material, its error on the fitting data, and the evaluations used."""

    material: MaterialParams
    error: FitError
    evaluations: int
    history: list[tuple[dict[str, float], FitError]]


def fit_material(
    start: MaterialParams,
    real: dict[str, Curves],
    simulator: Simulator,
    fields: Sequence[str],
    max_evals: int,
    use_rolls: bool,
    report: Callable[[str], None] = print,
) -> FitResult:
    """Bounded Nelder-Mead over ``fields`` (unit-scaled, log for stresses) from ``start``."""
    history: list[tuple[dict[str, float], FitError]] = []
    starts = list(real)

    def material_at(u: FloatArray) -> MaterialParams:
        values = {name: _from_unit(name, float(x)) for name, x in zip(fields, u, strict=True)}
        return dataclasses.replace(start, **values)  # type: ignore[arg-type]

    def objective(u: FloatArray) -> float:
        trial = material_at(u)
        values = {name: getattr(trial, name) for name in fields}
        for seen, seen_err in history:  # the bounds clip Nelder-Mead onto points it had
            if seen == values:
                return seen_err.objective
        err = fit_error(real, simulator.curves(trial, starts), use_rolls)
        history.append((values, err))
        shown = ", ".join(f"{k}={v:.4g}" for k, v in values.items())
        report(f"  [{len(history):2d}] {shown}: {describe(err)}")
        return err.objective

    u0 = np.array([_to_unit(name, float(getattr(start, name))) for name in fields])
    simplex = [u0] + [
        u0 + np.eye(len(fields))[k] * (0.15 if u0[k] < 0.85 else -0.15) for k in range(len(fields))
    ]
    minimize(
        objective,
        u0,
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * len(fields),
        options={
            "maxfev": max_evals,
            "initial_simplex": np.clip(simplex, 0, 1),
            "xatol": 0.01,
            "fatol": 0.01,
        },
    )
    best_values, best_err = min(history, key=lambda item: item[1].objective)
    best_values = {name: float(f"{v:.6g}") for name, v in best_values.items()}
    best = dataclasses.replace(start, **best_values)  # type: ignore[arg-type]
    return FitResult(best, best_err, len(history), history)
