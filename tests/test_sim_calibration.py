"""The calibration objective (mean and spread curves of runs, fit errors, break-up terms)
and ``dough calibrate``'s variants of a preset (``--set``) and of the rig (``--override``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from reference_data import EXP01

from dough_framework.cli import main
from dough_framework.sim.materials import MATERIAL_DIR, load_material
from dough_framework.workflows.calibration import (
    IOU_SCALE,
    LONG_RUNS_SCALE,
    MEDIAN_ROLLS_SCALE,
    QUANTITIES,
    ROLLS_SCALE,
    Run,
    Simulator,
    _mean_curves,
    break_up,
    fit_error,
    real_curves,
    welch_test,
)

LOGS = EXP01


def run(iou: list[float], height: float = 18.0) -> Run:
    at_s = np.full(len(iou), height - 1.0)
    at_s[-1] = np.nan  # no plan after the last capture
    return Run(np.array(iou), np.full(len(iou), height), at_s)


def test_mean_curves_count_the_runs_that_reached_each_iteration() -> None:
    c = _mean_curves([run([0.3, 0.5]), run([0.3, 0.5, 0.2, 0.1])])
    assert list(c.runs) == [2, 2, 1, 1]
    assert c.rolls == pytest.approx(2.0)
    assert c.final_iou == pytest.approx(0.3)
    assert c.final_ious == (0.5, 0.1)  # each run's own last row
    assert c.final_iou_std == pytest.approx(0.2)  # population std of 0.5 and 0.1
    assert c.final_iou_sample_std == pytest.approx(0.2 * 2**0.5)  # Bessel's correction
    assert c.iou[2] == pytest.approx(0.2)
    assert c.sd["iou"][1] == pytest.approx(0.0)
    assert np.isnan(c.sd["iou"][2])  # one run: no spread
    assert c.mean["height_at_s_mm"][1] == pytest.approx(17.0)  # the NaN of run 1 skipped


def test_the_final_max_height_is_each_runs_last_row_not_the_longest_runs() -> None:
    short, long = run([0.3, 0.5], 12.0), run([0.3, 0.5, 0.6, 0.7], 18.0)
    long.max_height_mm[-1] = np.nan  # a last row without a height: its last one counts
    c = _mean_curves([short, long])
    assert c.final_max_height_mm == pytest.approx(15.0)
    assert c.max_height_mm[2] == pytest.approx(18.0)  # the mean curve: the long run alone


def test_real_play_doh_final_heights_are_the_runs_own_last_rows() -> None:
    if not LOGS.is_dir():
        pytest.skip("reference logs not available")
    real = real_curves(LOGS, "play_doh")
    for start, curves in real.items():
        name = start.replace("_", "-")
        lasts = [  # the CSVs read apart: each run's last row, column 4 (metres)
            float(path.read_text().strip().splitlines()[-1].split(",")[3]) * 1e3
            for path in LOGS.glob(f"log_play-doh_*_{name}_target_shrink-disabled_*.csv")
        ]
        assert len(lasts) == 3
        assert curves.final_max_height_mm == pytest.approx(np.mean(lasts))


def test_welch_test_weighs_the_mean_difference_by_both_standard_errors() -> None:
    sim, real = [0.50, 0.55, 0.60, 0.45, 0.52], [0.30, 0.40, 0.35]
    result = welch_test(sim, real)
    assert result is not None
    t, p = result
    se = np.sqrt(np.var(sim, ddof=1) / len(sim) + np.var(real, ddof=1) / len(real))
    assert t == pytest.approx((np.mean(sim) - np.mean(real)) / se)
    assert 0.0 < p < 0.05
    assert welch_test(real, sim) == pytest.approx((-t, p))  # symmetric
    assert welch_test([0.40, 0.30, 0.35], real) == pytest.approx((0.0, 1.0))  # equal means
    noisier = welch_test(sim, [0.05, 0.65, 0.35])  # the same real mean, a wider spread
    assert noisier is not None and noisier[1] > p
    assert welch_test([0.5], real) is None  # one run has no spread
    assert welch_test([0.4, 0.4], [0.4, 0.4]) is None  # neither side varies


def test_the_spread_is_the_sample_standard_deviation_over_runs() -> None:
    c = _mean_curves([run([0.3, 0.4], 17.0), run([0.3, 0.5], 18.0), run([0.3, 0.9], 22.0)])
    assert c.sd["iou"][1] == pytest.approx(np.std([0.4, 0.5, 0.9], ddof=1))
    assert c.sd["max_height_mm"][0] == pytest.approx(np.std([17.0, 18.0, 22.0], ddof=1))


def test_identical_curves_score_zero_and_the_break_up_terms_count_for_early_stops() -> None:
    real = {"s": _mean_curves([run([0.3, 0.5, 0.4]), run([0.3, 0.5, 0.45, 0.4, 0.35])])}
    assert fit_error(real, real, use_rolls=True).objective == pytest.approx(0.0)
    longer = {"s": _mean_curves([run([0.3, 0.5, 0.4, 0.4, 0.4, 0.4]), run([0.3, 0.5, 0.5])])}
    without = fit_error(real, longer, use_rolls=False)
    err = fit_error(real, longer, use_rolls=True)
    assert err.rolls_error == pytest.approx(abs(3.5 - 3.0))
    assert err.final_iou_error == pytest.approx(abs(0.45 - 0.375))
    # the break-up distribution, runs pooled: rolls 2, 4 (real) against 5, 2
    assert err.median_rolls_error == pytest.approx(abs(3.5 - 3.0))
    assert err.long_runs_error == pytest.approx(0.5)
    extra = (
        err.rolls_error / ROLLS_SCALE
        + err.final_iou_error / IOU_SCALE
        + err.median_rolls_error / MEDIAN_ROLLS_SCALE
        + err.long_runs_error / LONG_RUNS_SCALE
    )
    terms = sum((err.rmse[q] + err.sd_rmse[q]) / scale for q, scale in QUANTITIES.items())
    assert err.objective - extra == pytest.approx(terms)
    # weighted by the real runs per iteration: the tail that one run alone reached
    # counts half as much as the iterations both reached
    assert err.iou_rmse < without.iou_rmse


def test_a_simulator_with_the_right_means_but_no_spread_is_penalised() -> None:
    real = {"s": _mean_curves([run([0.3, 0.4], 17.0), run([0.3, 0.6], 19.0)])}
    repeatable = {"s": _mean_curves([run([0.3, 0.5], 18.0), run([0.3, 0.5], 18.0)])}
    err = fit_error(real, repeatable, use_rolls=False)
    assert err.iou_rmse == pytest.approx(0.0) and err.max_height_rmse_mm == pytest.approx(0.0)
    assert err.sd_rmse["iou"] == pytest.approx(np.sqrt((0 + np.std([0.4, 0.6], ddof=1) ** 2) / 2))
    assert err.sd_rmse["max_height_mm"] == pytest.approx(np.std([17.0, 19.0], ddof=1))
    assert err.objective > 0.0


def test_real_kinetic_sand_runs_stopped_after_2_to_16_rolls() -> None:
    if not LOGS.is_dir():
        pytest.skip("reference logs not available")
    real = real_curves(LOGS, "kinetic_sand")
    assert set(real) == {"centroid_2d", "centroid_3d", "highest_point"}
    assert real["centroid_2d"].rolls == pytest.approx(23 / 3)  # 2, 16 and 5 rolls
    assert max(c.runs.size - 1 for c in real.values()) == 16
    assert real["highest_point"].final_iou == pytest.approx(0.339, abs=0.001)
    # 2, 16, 5 / 3, 4, 4 / 3, 3, 4 rolls: median 4, 2 of 9 lasting 5 or more
    assert break_up(real) == pytest.approx((4.0, 2 / 9))


def test_the_real_runs_spread_004_to_012_in_final_iou() -> None:
    if not LOGS.is_dir():
        pytest.skip("reference logs not available")
    stds = [
        c.final_iou_std
        for m in ("play_doh", "plasticine", "kinetic_sand")
        for c in real_curves(LOGS, m).values()
    ]
    assert min(stds) > 0.03 and max(stds) < 0.13
    for c in real_curves(LOGS, "play_doh").values():  # every quantity has a spread
        assert all(np.nanmax(c.sd[q]) > 0 for q in QUANTITIES)


# ---------------------------------------------------------------- --set and --override
#: Bad ``dough calibrate`` inputs and a part of the one-line error each one gets.
BAD_CALIBRATE_INPUTS = {
    ("--set", "bogus=1"): "--set bogus: no such material field",
    ("--set", "bow_wave"): "must be KEY=VALUE",
    ("--set", "bow_wave=null"): "bow_wave = None is not a number",
    ("--set", "bow_wave=1.5"): "bow_wave = 1.5 must be in [0, 1)",
    ("--set", "granular=maybe"): "granular = 'maybe' is not true or false",
    ("--set", "color_bgr=abc"): "color_bgr = 'abc' is not a list of 3 numbers",
    ("--override", "sensor.dough.offset_sigma_m=0.004"): "add --dry-run",
    ("--override", "start_point=centroid_2d", "--dry-run"): "start_point is set by the exp01",
    ("--override", "=3", "--dry-run"): "--override '=3' must be KEY=VALUE",
    ("--override", "material.bow_wave=0.2", "--dry-run"): "--set FIELD=VALUE",
    ("--override", "sensor.dough.offset_sigma_m=abc", "--dry-run"): "converted to Float",
    ("--override", "sensor.nozzle=1", "--dry-run"): "Could not override 'sensor.nozzle'",
}


#: Bad numbers that the argument parser refuses (its usage, then one error line).
BAD_CALIBRATE_NUMBERS = {
    ("--report-seeds", ""): "--report-seeds: expected comma-separated integers >= 0, got ''",
    ("--seeds", "0,-1"): "--seeds: expected comma-separated integers >= 0, got '0,-1'",
    ("--jobs", "0"): "--jobs: expected an integer >= 1, got '0'",
    ("--max-rolls", "-2"): "--max-rolls: expected an integer >= 1, got '-2'",
    ("--max-evals", "many"): "--max-evals: expected an integer >= 1, got 'many'",
}


def test_bad_numbers_are_refused_by_the_parser(capsys: pytest.CaptureFixture[str]) -> None:
    for extra, message in BAD_CALIBRATE_NUMBERS.items():
        with pytest.raises(SystemExit) as stop:
            main(["calibrate", "--evaluate", "--dry-run", *extra])
        assert stop.value.code == 2, extra
        assert message in capsys.readouterr().err.splitlines()[-1], extra


def test_bad_set_and_override_values_are_refused_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each is one line naming what is wrong (no run starts: the logs folder is empty),
    and no preset is written."""
    logs = tmp_path / "logs"
    logs.mkdir()
    presets = {p: p.read_bytes() for p in MATERIAL_DIR.glob("*.yaml")}
    for extra, message in BAD_CALIBRATE_INPUTS.items():
        argv = ["calibrate", "--logs", str(logs), "--materials", "play_doh", "--evaluate"]
        assert main([*argv, *extra]) == 2, extra
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (extra, err)
    assert {p: p.read_bytes() for p in MATERIAL_DIR.glob("*.yaml")} == presets


def test_a_rig_override_changes_the_simulated_runs_and_the_same_one_repeats_them() -> None:
    """The runs go through the kernel with the override: a dough placed 2 cm sigma off
    the centre rolls differently from the preset's, the same override gives the same
    curves again (one seed drives every draw)."""
    material = load_material("play_doh")
    plain = Simulator([0], 2).curves(material, ["centroid_2d"])["centroid_2d"]
    moved = Simulator([0], 2, overrides=["sensor.dough.offset_sigma_m=0.02"])
    once = moved.curves(material, ["centroid_2d"])["centroid_2d"]
    again = moved.curves(material, ["centroid_2d"])["centroid_2d"]
    assert len(once.iou) == len(plain.iou) == 3  # the start and 2 rolls
    assert not np.allclose(once.iou, plain.iou)
    for q in QUANTITIES:
        np.testing.assert_array_equal(once.mean[q], again.mean[q])


def test_set_scores_the_changed_preset_and_dry_run_writes_nothing(
    capsys: pytest.CaptureFixture[str],
) -> None:
    if not LOGS.is_dir():
        pytest.skip("reference logs not available")
    presets = {p: p.read_bytes() for p in MATERIAL_DIR.glob("*.yaml")}
    argv = ["calibrate", "--materials", "play_doh", "--evaluate", "--dry-run"]
    assert main([*argv, "--report-seeds", "0", "--set", "rolling_stress_factor=6"]) == 0
    out = capsys.readouterr().out
    assert "play_doh: the preset with rolling_stress_factor=6" in out
    assert "rolling_stress_factor=6;" in out.splitlines()[-1]  # the scored values
    assert {p: p.read_bytes() for p in MATERIAL_DIR.glob("*.yaml")} == presets
