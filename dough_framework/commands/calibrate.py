"""``dough calibrate``: fit the simulated materials to the real exp01 logs.

For each material, a bounded Nelder-Mead search (:mod:`dough_framework.workflows.calibration`)
runs the exp01 conditions (T4.0, end point Target, shrink disabled, the three start
methods) through the kernel on the simulated rig and matches the mean and the spread
of the IoU, max height and height at S per iteration of the real runs
(``--fields spread`` fits the material's run-to-run variation alone, with the other
fields as they are). The best values and their fit errors are
written into ``conf/material/<name>.yaml`` (``--dry-run`` only prints them). Only
exp01 is used for fitting; the paper's other conditions stay for validation.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dough_framework.commands.key_values import key_values
from dough_framework.errors import ConfigError
from dough_framework.progress import Progress
from dough_framework.sim.materials import (
    MATERIAL_DIR,
    MaterialFit,
    MaterialParams,
    load_material,
    material_yaml,
)
from dough_framework.workflows.calibration import (
    BOUNDS,
    EXP01,
    FIT_FIELDS,
    QUANTITIES,
    SPREAD_FIELDS,
    START_METHODS,
    VALIDATION,
    Curves,
    Simulator,
    describe,
    fit_error,
    fit_material,
    real_curves,
    run_overrides,
    welch_test,
)

#: The real logs next to the repository (the reference data of the project).
DEFAULT_LOGS = (
    Path(__file__).resolve().parents[2].parent
    / "shared"
    / "reference"
    / "robotic-dough-shaping"
    / "logs"
    / "exp01"
)

#: Run config keys that the exp01 conditions, the calibration's runs or the material
#: being fitted set: ``--override`` may change the simulated rig, not these.
FIXED_KEYS = frozenset(
    {"start_point", "end_point", "shrink", "target", "sensor", "actuator", "seed", "max_rolls"}
)


def _seeds(text: str) -> list[int]:
    """``0,1,2`` as seeds: one or more integers >= 0, as a run's ``seed`` takes."""
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 0, got {text!r}")
    return seeds


def _at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value

    return parse


class _DefaultsShown(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except the unset ones (None, a flag's False)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "calibrate",
        help="fit the simulated materials to the real exp01 logs",
        description=(
            "Fit each material's preset to the real exp01 logs (T4.0, end point Target, "
            "shrink disabled, the three start methods): a bounded Nelder-Mead search runs "
            "these conditions through the kernel on the simulated rig and matches the mean "
            "and spread of the IoU, max height and height at S per iteration. Writes the "
            "best values and their fit errors into conf/material/<name>.yaml (--dry-run: "
            "print only). A progress bar shows the evaluations done and the time left."
        ),
        formatter_class=_DefaultsShown,
    )
    parser.add_argument("--logs", type=Path, default=DEFAULT_LOGS, help="folder of exp01 CSV logs")
    parser.add_argument(
        "--materials",
        default=",".join(FIT_FIELDS),
        help="comma-separated materials to fit",
    )
    parser.add_argument(
        "--fields",
        default=None,
        help="comma-separated fields to fit (default: the material's own, e.g. "
        f"{','.join(FIT_FIELDS['play_doh'])}; 'spread' for the run-to-run variation)",
    )
    parser.add_argument(
        "--max-evals", type=_at_least(1), default=30, help="simulations per material"
    )
    parser.add_argument(
        "--seeds",
        type=_seeds,
        default=None,
        help="seeds per condition while fitting (default: 0; 0-5 when fitting 'spread', "
        "which is matched to standard deviations over runs)",
    )
    parser.add_argument(
        "--report-seeds", type=_seeds, default=[0, 1, 2], help="seeds for the reported fit error"
    )
    parser.add_argument(
        "--max-rolls",
        type=_at_least(1),
        default=None,
        help="stop runs after this many rolls while fitting",
    )
    parser.add_argument(
        "--jobs", type=_at_least(1), default=1, help="parallel simulations (processes)"
    )
    parser.add_argument(
        "--evaluate",
        action="store_true",
        help="no search: score the presets as they are (and record the errors)",
    )
    parser.add_argument(
        "--validate",
        action="store_true",
        help="then run the paper's other Play-Doh conditions (experiments C, E) and compare",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="start the search from (with --evaluate: score) each preset with this material "
        "field changed; repeatable, e.g. --set rolling_stress_factor=6 --set flow_stress_pa=5e3",
    )
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a run config override for every simulated run, to fit or score on another rig "
        "(with --dry-run: the preset would not record it); repeatable, e.g. --override "
        "sensor.dough.offset_sigma_m=0.004",
    )
    parser.add_argument("--dry-run", action="store_true", help="print, do not write the presets")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.logs.is_dir():
        raise ConfigError(f"no exp01 logs at {args.logs}; pass --logs FOLDER")
    names = [n.strip() for n in args.materials.split(",") if n.strip()]
    unknown = [n for n in names if n not in FIT_FIELDS]
    if unknown:
        raise ConfigError(
            f"cannot calibrate {', '.join(unknown)}; choose from {', '.join(FIT_FIELDS)}"
        )
    fields = [f.strip() for f in (args.fields or "").split(",") if f.strip()]
    if set(fields) - set(BOUNDS):
        raise ConfigError(
            f"--fields: cannot fit {', '.join(sorted(set(fields) - set(BOUNDS)))}; "
            f"choose from {', '.join(BOUNDS)}"
        )
    most = len(fields) if fields else len(max(FIT_FIELDS.values(), key=len))
    if args.max_evals < most + 1:
        raise ConfigError(f"--max-evals must allow at least one simplex ({most + 1} simulations)")
    args.fields = fields or None
    args.changes = _material_changes(args.set)
    presets = [_with_changes(load_material(name), args.changes) for name in names]
    overrides = _rig_overrides(args.override, args.dry_run)
    fitting = Simulator(
        _fitting_seeds(args.seeds, [] if args.evaluate else fields),
        args.max_rolls,
        args.jobs,
        overrides,
    )
    reporting = Simulator(args.report_seeds, None, args.jobs, overrides)
    try:
        for preset in presets:
            _calibrate(preset, args, fitting, reporting)
        if args.validate:
            _validate(reporting, args.changes)
    finally:
        fitting.close()
        reporting.close()
    return 0


def _material_changes(pairs: list[str]) -> dict[str, Any]:
    """The ``--set FIELD=VALUE`` pairs as material fields and values."""
    names = sorted({f.name for f in dataclasses.fields(MaterialParams)} - {"name", "fit"})
    changes = key_values(pairs, "--set")
    for key in changes:
        if key not in names:
            raise ConfigError(
                f"--set {key}: no such material field; choose from {', '.join(names)}"
            )
    return changes


def _std_ratio(sim: Curves, real: Curves) -> str:
    """The final IoU's spread, sim over real, compared like with like: both sample stds
    (the population std of 3 real runs reads low against one of 10 or 30 sim runs)."""
    a, b = sim.final_iou_sample_std, real.final_iou_sample_std
    return f"; sample std ratio sim/real {a / b:.2f}" if math.isfinite(a) and b > 0 else ""


def _welch(sim: Sequence[float], real: Sequence[float]) -> str:
    """Whether the runs tell the two means apart: Welch's t and its p-value."""
    test = welch_test(sim, real)
    return f"Welch t {test[0]:+.1f}, p {test[1]:.2g}" if test else ""


def _shown(values: dict[str, Any]) -> str:
    """``field=value, ...``, numbers to 4 significant digits."""
    return ", ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()
    )


def _with_changes(material: MaterialParams, changes: dict[str, Any]) -> MaterialParams:
    """``material`` with the ``--set`` fields, checked as a preset's are."""
    if not changes:
        return material
    return MaterialParams.from_mapping({**dataclasses.asdict(material), **changes})


def _rig_overrides(overrides: list[str], dry_run: bool) -> list[str]:
    """The ``--override`` run overrides, refused when they would change what the fit is
    about (the exp01 conditions, the material) or when a preset would be written, and
    composed once here, so that a bad one fails now with its reason."""
    if not overrides:
        return []
    for override in overrides:
        key, equals, _ = override.lstrip("+~").partition("=")
        key = key.strip()
        if not key or not (equals or override.startswith("~")):  # ~KEY deletes
            raise ConfigError(
                f"--override {override!r} must be KEY=VALUE, e.g. sensor.dough.offset_sigma_m=0.004"
            )
        if key in FIXED_KEYS or key.split(".")[0] in ("material", "observers"):
            raise ConfigError(
                f"--override {override}: {key} is set by the exp01 conditions or by the "
                "material being fitted; change a material field with --set FIELD=VALUE and "
                "the rig with --override, e.g. sensor.dough.offset_sigma_m=0.004"
            )
    if not dry_run:
        raise ConfigError(
            "--override changes the simulated rig, which a preset does not record (its fit "
            "errors would not come back in a plain run); add --dry-run"
        )
    from hydra.errors import HydraException

    from dough_framework.app import compose_config

    condition = [f"start_point={START_METHODS[0]}", *EXP01, *overrides]
    try:  # the first run's composition, as a worker does it
        compose_config(run_overrides("play_doh", condition, seed=0))
    except HydraException as exc:
        cause = f" ({exc.__cause__})".replace("\n", " ") if exc.__cause__ else ""
        raise ConfigError(f"--override: {str(exc).splitlines()[0]}{cause}") from None
    return list(overrides)


def _fitting_seeds(seeds: list[int] | None, fields: list[str]) -> list[int]:
    """The seeds per condition of a search: a spread field is fitted to the sample
    standard deviations over runs, so it needs two or more (six by default)."""
    spread = [f for f in fields if f in SPREAD_FIELDS]
    if seeds is None:
        return list(range(6)) if spread else [0]
    if spread and len(set(seeds)) < 2:
        raise ConfigError(
            f"--fields {','.join(spread)} is fitted to the spread over runs, which one seed "
            "per condition does not have; pass two or more, e.g. --seeds 0,1,2,3,4,5 "
            "(the default when fitting it)"
        )
    return seeds


def _calibrate(
    preset: MaterialParams, args: argparse.Namespace, fitting: Simulator, reporting: Simulator
) -> None:
    """Fit (or with ``--evaluate`` score) ``preset``, print its errors, write it."""
    began = time.perf_counter()
    name = preset.name
    real = real_curves(args.logs, name)
    use_rolls = any(c.rolls < 40 for c in real.values())
    fields = args.fields or FIT_FIELDS[name]
    if args.changes:
        print(f"{name}: the preset with {_shown(args.changes)}")
    if args.evaluate:
        material, evaluations = preset, preset.fit.evaluations
    else:
        print(f"{name}: fitting {', '.join(fields)} to {len(real)} start methods of {args.logs}")
        with Progress(args.max_evals, f"{name}: fit", "evaluations") as bar:
            result = fit_material(
                preset,
                real,
                fitting,
                fields,
                args.max_evals,
                use_rolls,
                report=lambda line: bar.update(note=line.strip()),
            )
        material, evaluations = result.material, result.evaluations
    sim = reporting.curves(material, list(real))
    error = fit_error(real, sim, use_rolls)
    n_runs = len(args.report_seeds)
    fitted_fields = list(dict.fromkeys([*preset.fit.fitted, *([] if args.evaluate else fields)]))
    fit = MaterialFit(
        fitted=fitted_fields,
        data=f"exp01 (T4.0, end target, no shrink; {', '.join(real)}); sim N = {n_runs}",
        iou_rmse=round(error.iou_rmse, 4),
        max_height_rmse_mm=round(error.max_height_rmse_mm, 3),
        height_at_s_rmse_mm=round(error.rmse["height_at_s_mm"], 3),
        sd_rmse={q: round(v, 4) for q, v in error.sd_rmse.items()},
        objective=round(error.objective, 3),
        rolls_error=round(error.rolls_error, 2) if use_rolls else None,
        median_rolls_error=round(error.median_rolls_error, 2) if use_rolls else None,
        long_runs_error=round(error.long_runs_error, 3) if use_rolls else None,
        final_iou_error=round(error.final_iou_error, 4) if use_rolls else None,
        evaluations=evaluations,
    )
    for start, r in real.items():
        s = sim[start]
        iou_test = _welch(s.final_ious, r.final_ious)
        height_test = _welch(s.final_max_heights_mm, r.final_max_heights_mm)
        print(
            f"  {start:14s} final IoU sim {s.final_iou:.3f} +- {s.final_iou_std:.3f}, real "
            f"{r.final_iou:.3f} +- {r.final_iou_std:.3f} (population std"
            + _std_ratio(s, r)
            + (f"; {iou_test}" if iou_test else "")
            + f"); final max height sim {s.final_max_height_mm:.1f} mm, "
            f"real {r.final_max_height_mm:.1f}"
            + (f" ({height_test})" if height_test else "")
            + (
                f"; rolls before the stop: sim {s.rolls:.1f}, real {r.rolls:.1f}"
                if use_rolls
                else ""
            )
        )
    fitted = dataclasses.replace(material, fit=fit)
    values = _shown({f: getattr(fitted, f) for f in dict.fromkeys([*fields, *args.changes])})
    print(
        f"{name}: {values}; {describe(error)} (seeds {args.report_seeds}), "
        f"{evaluations} evaluations, {time.perf_counter() - began:.0f} s"
    )
    if args.dry_run:
        return
    header = (
        f"{name}: calibrated by `dough calibrate` against the real exp01 logs.\n"
        f"Fitted: {', '.join(fitted_fields)}.\n"
        "The other fields are priors (docs/SIMULATOR.md).\n"
        + (f"Set by `dough calibrate --set`: {_shown(args.changes)}.\n" if args.changes else "")
        + f"Fit error (mean and spread curves of all start methods, seeds {args.report_seeds}):\n"
        f"IoU RMSE {error.iou_rmse:.3f}, max height RMSE {error.max_height_rmse_mm:.2f} mm, "
        f"height at S RMSE {error.rmse['height_at_s_mm']:.2f} mm;\nspread RMSE: "
        + ", ".join(f"{q} {error.sd_rmse[q]:.3g}" for q in QUANTITIES)
        + (
            f",\nrolls before the stop off by {error.rolls_error:.1f} (median by "
            f"{error.median_rolls_error:.1f}, share of runs >= 5 rolls by "
            f"{error.long_runs_error:.2f}), final IoU off by {error.final_iou_error:.3f}."
            if use_rolls
            else "."
        )
    )
    path = MATERIAL_DIR / f"{name}.yaml"
    path.write_text(material_yaml(fitted, header))
    print(f"{name}: wrote {path}")


def _validate(simulator: Simulator, changes: dict[str, Any]) -> None:
    """Experiments E and C of the paper with the Play-Doh preset (not used for fitting)
    and the ``--set`` changes."""
    curves = simulator.conditions(_with_changes(load_material("play_doh"), changes), VALIDATION)
    print("validation (Play-Doh, Highest-Point; paper: smaller targets gain IoU faster,")
    print("best run above 0.90 at T3.5; Current beats Target at T4.5, especially late):")
    for label, c in curves.items():
        print(
            f"  {label:15s} IoU {c.iou[0]:.3f} -> {c.final_iou:.3f} "
            f"(gain {c.final_iou - c.iou[0]:+.3f}, "
            f"after 10 rolls {c.iou[min(10, len(c.iou) - 1)] - c.iou[0]:+.3f}), "
            f"max height {c.max_height_mm[0]:.1f} -> {c.final_max_height_mm:.1f} mm"
        )
