"""Replay: the sensor/actuator session, the --check command and its refusals."""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import pytest
from record_samples import rewrite

from dough_framework.commands import replay as replay_command
from dough_framework.errors import RecordingError
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.format import Topic
from dough_framework.recording.reader import RecordingWarning, read_recording
from dough_framework.recording.replay_session import ReplaySession
from dough_framework.types import Stroke
from dough_framework.workflows.replay import check_replay, replay_config

FIXTURE = (
    Path(__file__).resolve().parents[1] / "recordings/play_doh_highest_point_target_disabled.mcap"
)


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    if not FIXTURE.is_file():
        pytest.fail(f"{FIXTURE} is missing: run scripts/make_fixtures.py")
    return build_plugin_manager()


def cli(path: Path, *extra: str) -> int:
    parser = argparse.ArgumentParser()
    replay_command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["replay", str(path), *extra])
    return int(args.func(args))


def edit_json(topic: str, which: int, change: object) -> object:
    def edit(t: str, n: int, data: bytes) -> bytes:
        if t != topic or n != which:
            return data
        value = json.loads(data)
        change(value)  # type: ignore[operator]
        return json.dumps(value).encode()

    return edit


def test_session_plays_frames_clock_and_rolls_in_order(pm: DoughPluginManager) -> None:
    rec = read_recording(FIXTURE)
    session = ReplaySession(rec)
    for r in rec.records:
        assert session.now() == r.time_s
        frame = session.capture()
        assert frame.index == rec.frame_of[r.iteration]
        if r.plan is not None and r.roll is not None:
            assert session.execute(r.plan.stroke) == r.roll
    assert not session.divergences
    with pytest.raises(RecordingError, match="end of recording"):
        session.capture()


def test_session_notes_a_different_stroke() -> None:
    rec = read_recording(FIXTURE)
    session = ReplaySession(rec)
    session.capture()
    recorded = rec.records[0].plan
    assert recorded is not None
    s = recorded.stroke
    moved = Stroke(s.kind, (s.start[0] + 0.01, *s.start[1:]), s.end, s.yaw, s.pin_along_motion)
    assert session.execute(moved) == rec.records[0].roll
    assert [d.field for d in session.divergences] == ["stroke.start"]
    assert session.divergences[0].iteration == 0


def test_check_command_passes_on_a_fixture(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli(FIXTURE, "--check") == 0
    assert "no divergence" in capsys.readouterr().out


def test_check_command_reports_a_changed_metric(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.mcap"
    rewrite(FIXTURE, bad, edit=edit_json(Topic.METRICS, 2, lambda m: m.update(iou=0.123)))
    assert cli(bad, "--check") == 1
    out = capsys.readouterr().out
    assert "iteration 2: metrics.iou: recorded 0.123, now 0." in out
    assert out.count("iteration") >= 2 and "1 divergences" in out
    assert cli(bad) == 0  # without --check a divergence is reported, not an error


def test_check_sees_another_policy(tmp_path: Path, pm: DoughPluginManager) -> None:
    other = tmp_path / "other.mcap"

    def centroid(run: dict) -> None:
        run["config"]["start_point"] = {"name": "centroid_3d"}

    rewrite(FIXTURE, other, edit=edit_json(Topic.RUN, 0, centroid))
    with pytest.warns(RecordingWarning, match="stroke fields differ"):
        fields = {d.field for d in check_replay(other, pm).divergences}
    assert {"S", "E", "stroke.start"} <= fields


def test_a_cut_recording_replays_what_it_holds(tmp_path: Path, pm: DoughPluginManager) -> None:
    cut = tmp_path / "cut.mcap"
    data = FIXTURE.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        report = check_replay(cut, pm)
    assert 0 < len(report.recording.records) < 6
    assert "end of recording" in report.result.stop_reason
    assert not report.divergences, "\n".join(map(str, report.divergences))


def test_a_missing_frame_is_skipped_with_a_warning(tmp_path: Path) -> None:
    holed = tmp_path / "holed.mcap"
    rewrite(FIXTURE, holed, keep=lambda topic, n: not (topic == Topic.COLOR and n == 2))
    with pytest.warns(RecordingWarning, match="frame 2 is missing"):
        rec = read_recording(holed)
    with pytest.warns(RecordingWarning, match="iteration 2 has no frame; skipped"):
        session = ReplaySession(rec)
    played = []
    while True:
        try:
            played.append(session.capture().index)
        except RecordingError:
            break
    assert played == [0, 1, 3, 4, 5]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: c.update(_target_="os.system"), "'_target_' looks like an import directive"),
        (
            lambda c: c["perception"].update(_partial_=True),
            "'perception._partial_' looks like an import",
        ),
        (lambda c: c.update(start_point={"name": "evil"}), "start_point 'evil', which is not"),
        (lambda c: c["rig"].update(name="x.y:z"), "rig 'x.y:z', which is not a registered"),
        (lambda c: c.update(t_max="${oc.env:HOME}"), "interpolation"),
    ],
)
def test_stored_config_that_could_name_code_is_refused(
    tmp_path: Path, pm: DoughPluginManager, change: object, message: str
) -> None:
    bad = tmp_path / "bad.mcap"
    rewrite(FIXTURE, bad, edit=edit_json(Topic.RUN, 0, lambda run: change(run["config"])))  # type: ignore[operator]
    with pytest.raises(RecordingError, match=message):
        replay_config(read_recording(bad), pm)
    assert cli(FIXTURE) == 0  # the fixture itself is fine


def test_replay_needs_a_recording_path(pm: DoughPluginManager, tmp_path: Path) -> None:
    from dough_framework.app import compose_config
    from dough_framework.errors import ConfigError
    from dough_framework.kernel import run_episode

    config = compose_config(["sensor=replay", "actuator=replay"], pm)
    config["observers"] = {}
    with pytest.raises(ConfigError, match="sensor.recording=PATH"):
        run_episode(config, tmp_path, pm)
