"""Recordings: round trip, determinism, crash tolerance, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from dough_framework.plugins.observers.recorder import Recorder, RecorderParams
from record_samples import CONFIG, context, drive, rewrite

from dough_framework.errors import ConfigError, RecordingError
from dough_framework.recording.csv_log import read_log
from dough_framework.recording.format import FORMAT_VERSION, METADATA_NAME, Topic
from dough_framework.recording.reader import RecordingWarning, read_recording

N = 5


def record_run(folder: Path, n: int = N, seed: int = 0) -> tuple[Path, list]:
    folder.mkdir(parents=True, exist_ok=True)
    ctx = context(folder)
    records = drive(Recorder(RecorderParams(name="recorder"), ctx), ctx, n, seed)
    return folder / "recording.mcap", records


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    return record_run(tmp_path_factory.mktemp("rec"))


def test_round_trip_keeps_everything(recorded: tuple[Path, list]) -> None:
    path, records = recorded
    rec = read_recording(path)
    assert rec.complete and rec.stop_reason == "max rolls" and not rec.warnings
    assert rec.format_version == FORMAT_VERSION and rec.seed == 7 and rec.config == CONFIG
    assert [asdict(r) for r in rec.records] == [asdict(r) for r in records]
    assert rec.frame_of == {i: i for i in range(N)}
    rng = np.random.default_rng(0)
    from record_samples import frame, observation, record

    for i, got in enumerate(rec.frames):
        want = frame(i, rng)
        obs = observation(want, rng)
        record(i, want, rng)
        assert got.index == i and got.stamp == want.stamp and got.tactile_n == want.tactile_n
        assert np.array_equal(got.color, want.color)  # BGR order survives rgb8
        assert got.depth is not None and np.array_equal(got.depth, want.depth)
        assert got.intrinsics == want.intrinsics
        assert got.camera_to_base is not None and want.camera_to_base is not None
        assert np.array_equal(got.camera_to_base, want.camera_to_base)
        seen = rec.observations[i]
        assert np.array_equal(seen.outline, obs.outline) and seen.n_fragments == 1
        assert seen.cloud is not None and np.allclose(seen.cloud, obs.cloud, atol=1e-7)
    assert rec.target is not None and rec.target.params == {"center_px": [31, 23], "radius_px": 5}


def test_same_content_gives_identical_bytes(tmp_path: Path, recorded: tuple[Path, list]) -> None:
    again, _ = record_run(tmp_path / "again")
    assert again.read_bytes() == recorded[0].read_bytes()
    other, _ = record_run(tmp_path / "other", seed=1)
    assert other.read_bytes() != recorded[0].read_bytes()


def test_same_seed_gives_a_byte_identical_simulated_run(tmp_path: Path) -> None:
    """A real simulated run through the recorder's worker thread: the same config and
    seed give the same recording and log, byte for byte; another seed another file."""
    from dough_framework.app import compose_config
    from dough_framework.kernel import run_episode
    from dough_framework.plugin_manager import build_plugin_manager

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()

    def run(name: str, seed: int) -> tuple[bytes, bytes]:
        overrides = ["observers=[recorder]", "max_rolls=2", f"seed={seed}", "+resolution=qvga"]
        run_episode(compose_config(overrides, pm), tmp_path / name, pm)
        folder = tmp_path / name
        return (folder / "recording.mcap").read_bytes(), (folder / "log.csv").read_bytes()

    first = run("a", 3)
    assert run("b", 3) == first
    assert run("c", 4)[0] != first[0]


def test_start_time_offsets_every_message_time(tmp_path: Path, recorded: tuple[Path, list]) -> None:
    """``start_time_ns`` moves every log time and every Foxglove timestamp by the same
    amount (viewers then show the date) and changes nothing that is read back."""
    from mcap.reader import make_reader

    from dough_framework.recording import foxglove as fx

    start = 1_765_951_200_000_000_000  # 2025-12-17 06:00 UTC
    ctx = context(tmp_path)
    drive(Recorder(RecorderParams(name="recorder", start_time_ns=start), ctx), ctx, N)
    shifted = tmp_path / "recording.mcap"

    def times(path: Path) -> list[tuple[str, int, int | None]]:
        out = []
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages():
                stamp = None
                if schema is not None and schema.encoding == "protobuf":
                    decoded = fx.SCHEMAS[schema.name]()
                    decoded.ParseFromString(message.data)
                    stamp = decoded.timestamp.ToNanoseconds()
                out.append((channel.topic, message.log_time, stamp))
        return out

    base, moved = times(recorded[0]), times(shifted)
    assert [t for t, _, _ in moved] == [t for t, _, _ in base]
    assert all(m[1] == b[1] + start for m, b in zip(moved, base, strict=True))
    assert all(m[2] == b[2] + start for m, b in zip(moved, base, strict=True) if b[2] is not None)
    got, want = read_recording(shifted), read_recording(recorded[0])
    assert [asdict(r) for r in got.records] == [asdict(r) for r in want.records]
    assert got.start_time_ns == start and want.start_time_ns == 0
    with pytest.raises(ConfigError, match="start_time_ns -1 is negative"):
        Recorder(RecorderParams(name="recorder", start_time_ns=-1), context(tmp_path / "x"))


def test_plan_predictions_round_trip_and_older_files_lack_them(
    tmp_path: Path, recorded: tuple[Path, list]
) -> None:
    path, records = recorded
    rec = read_recording(path)
    planned = [r.plan for r in rec.records if r.plan is not None]
    assert planned and all(p.predicted_iou is not None and p.estimates for p in planned)

    def strip(topic: str, n: int, data: bytes) -> bytes:  # as written before the fields
        if topic != Topic.PLAN:
            return data
        value = json.loads(data)
        if value["plan"] is not None:
            del value["plan"]["predicted_iou"], value["plan"]["estimates"]
        return json.dumps(value).encode()

    old = tmp_path / "old.mcap"
    rewrite(path, old, edit=strip)
    again = read_recording(old)
    for got, want in zip(again.records, records, strict=True):
        if want.plan is not None:
            assert got.plan is not None and got.plan.predicted_iou is None
            assert got.plan.estimates == {} and got.plan.stroke == want.plan.stroke


def test_csv_log_reads_back_in_the_original_format(recorded: tuple[Path, list]) -> None:
    path, records = recorded
    log = read_log(path.parent / "log.csv")
    assert log.material == "play_doh" and log.start_method == "highest_point"
    assert log.shrink == "side" and log.params["side_shrink"] is True
    assert log.target_center_px == (31.0, 23.0) and log.target_radius_px == 5.0
    assert list(log.iteration) == list(range(N))
    assert np.array_equal(log.iou, [r.metrics.iou_px for r in records])
    heights = [np.nan if r.height_at_s is None else r.height_at_s for r in records]
    assert np.array_equal(log.height_at_s_m, heights, equal_nan=True)


def test_every_cut_keeps_the_complete_iterations(recorded: tuple[Path, list]) -> None:
    path, records = recorded
    data = path.read_bytes()
    cut = path.parent / "cut.mcap"
    kept = []
    for n in np.linspace(100, len(data) - 1, 29).astype(int):
        cut.write_bytes(data[:n])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                rec = read_recording(cut)
            except RecordingError as exc:  # cut inside the first iteration
                assert "cut before its first iteration" in str(exc)
                kept.append(0)
                continue
        assert any("truncated" in str(w.message) for w in caught)
        assert not rec.complete or len(rec.records) == N  # only the end magic was cut
        assert [asdict(r) for r in rec.records] == [asdict(r) for r in records[: len(rec.records)]]
        assert len(rec.frames) == len(rec.records)
        kept.append(len(rec.records))
    assert kept == sorted(kept) and kept[0] == 0 and kept[-1] == N and len(set(kept)) == N + 1


def test_sigkill_mid_run_leaves_completed_iterations(tmp_path: Path) -> None:
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from pathlib import Path
        from record_samples import context, drive
        from dough_framework.plugins.observers.recorder import Recorder, RecorderParams
        ctx = context(Path({str(tmp_path)!r}))
        def after(i):
            print(i, flush=True)
            if i == 2:
                time.sleep(60)
        drive(Recorder(RecorderParams(name="recorder"), ctx), ctx, 6, after=after)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    lines = [proc.stdout.readline().strip() for _ in range(3)]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert lines == ["0", "1", "2"]
    with pytest.warns(RecordingWarning, match="truncated"):
        rec = read_recording(tmp_path / "recording.mcap")
    assert [r.iteration for r in rec.records] == [0, 1, 2] and len(rec.frames) == 3
    assert all(r.roll is not None and r.roll.ok for r in rec.records)
    assert not rec.complete and rec.stop_reason is None
    assert list(read_log(tmp_path / "log.csv").iteration) == [0, 1, 2]


def test_failed_write_on_the_worker_stops_the_run_with_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A write that fails on the recorder's worker thread (here the depth of frame 2,
    after its colour was added) is raised in the loop at that iteration's end as a
    RecordingError naming the file; nothing after it reaches the file or the log, which
    both keep iterations 0 and 1."""
    from dough_framework.recording import foxglove as fx

    depth_image, calls = fx.depth_image, [0]

    def failing_depth(*args: Any) -> Any:
        calls[0] += 1
        if calls[0] == 3:
            raise OSError(28, "No space left on device")
        return depth_image(*args)

    monkeypatch.setattr(fx, "depth_image", failing_depth)
    ctx = context(tmp_path)
    recorder = Recorder(RecorderParams(name="recorder"), ctx)
    with pytest.raises(RecordingError, match=r"recording\.mcap: writing failed .*No space"):
        drive(recorder, ctx, 5)
    recorder.dough_run_end(ctx=ctx, records=[], stop_reason="x")  # reported once: no raise
    with pytest.warns(RecordingWarning, match="truncated"):
        rec = read_recording(tmp_path / "recording.mcap")
    assert [r.iteration for r in rec.records] == [0, 1] and len(rec.frames) == 2
    assert list(read_log(tmp_path / "log.csv").iteration) == [0, 1]


# ---------------------------------------------------------------- bad input
def test_missing_file_and_empty_file(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="cannot open"):
        read_recording(tmp_path / "nope.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(RecordingError, match="empty.mcap.*empty or not an MCAP"):
        read_recording(tmp_path / "empty.mcap")


def test_foreign_files_are_refused(tmp_path: Path, recorded: tuple[Path, list]) -> None:
    png = tmp_path / "image.mcap"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    with pytest.raises(RecordingError, match="image.mcap: not an MCAP file"):
        read_recording(png)
    other = tmp_path / "ros.mcap"
    rewrite(recorded[0], other, profile="ros2")
    with pytest.raises(RecordingError, match="profile 'ros2'"):
        read_recording(other)
    headless = tmp_path / "headless.mcap"
    rewrite(recorded[0], headless, keep=lambda topic, n: topic != Topic.RUN)
    with pytest.raises(RecordingError, match="no dough_framework run header"):
        read_recording(headless)


def test_newer_format_version_is_refused(tmp_path: Path, recorded: tuple[Path, list]) -> None:
    newer = tmp_path / "newer.mcap"
    rewrite(recorded[0], newer, metadata={"format_version": str(FORMAT_VERSION + 1)})
    with pytest.raises(
        RecordingError, match=f"newer.mcap: .*version {FORMAT_VERSION + 1} is newer"
    ):
        read_recording(newer)
    assert METADATA_NAME == "dough_recording"


def test_missing_frame_warns_and_is_skipped(tmp_path: Path, recorded: tuple[Path, list]) -> None:
    holed = tmp_path / "holed.mcap"
    rewrite(recorded[0], holed, keep=lambda topic, n: not (topic == Topic.COLOR and n == 2))
    with pytest.warns(RecordingWarning, match="frame 2 is missing \\(no colour image\\)"):
        rec = read_recording(holed)
    assert [f.index for f in rec.frames] == [0, 1, 3, 4]
    assert len(rec.records) == N and rec.complete


def test_a_camera_image_that_does_not_decode_fails_where_it_did(
    tmp_path: Path, recorded: tuple[Path, list]
) -> None:
    """Images are decoded as their chunk is read; one that does not decode (in a chunk
    that passes its checks) still fails as the frame or message it belongs to."""
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    def short_pixels(topic: str, n: int, data: bytes) -> bytes:
        if topic != Topic.COLOR or n != 2:
            return data
        msg = RawImage()
        msg.ParseFromString(data)
        msg.data = msg.data[:-5]
        return msg.SerializeToString()

    bad = tmp_path / "bad.mcap"
    rewrite(recorded[0], bad, edit=short_pixels)
    with pytest.raises(RecordingError, match="frame 2 is corrupt: rgb8 image of .* 230395 bytes;"):
        read_recording(bad)
    cut = {(Topic.COLOR, 1)}
    rewrite(recorded[0], bad, edit=lambda topic, n, data: data[:-3] if (topic, n) in cut else data)
    with pytest.raises(RecordingError, match="bad /camera/color message at t=.*ends inside"):
        read_recording(bad)
    assert len(read_recording(bad, frames=False).records) == N


def test_a_read_holds_one_decompressed_chunk_at_a_time(recorded: tuple[Path, list]) -> None:
    """Each frame chunk is decoded into its frame as it is read and then let go: the
    read's peak memory is the file, the frames and about one chunk, not every chunk."""
    import tracemalloc

    path = recorded[0]
    tracemalloc.start()
    try:
        rec = read_recording(path)
        kept, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    frame = max(f.color.nbytes + (0 if f.depth is None else f.depth.nbytes) for f in rec.frames)
    assert len(rec.frames) == N
    assert peak - kept < path.stat().st_size + 2 * frame


def test_recording_opens_in_rerun(recorded: tuple[Path, list]) -> None:
    """Rerun's own MCAP reader decodes the Foxglove schemas into images, a pinhole,
    transforms and clouds."""
    from record_samples import frame
    from rerun.chunk import McapReader

    rows: dict[str, dict[str, list]] = {}
    for chunk in McapReader(recorded[0], timeline_type="duration_ns").stream():
        batch = chunk.to_record_batch()
        cols = rows.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    assert len(rows["/camera/color"]["Image:buffer"]) == N
    assert len(rows["/camera/depth"]["Image:buffer"]) == N
    assert len(rows["/camera/calibration"]["Pinhole:image_from_camera"]) == N
    assert len(rows["/tf"]["Transform3D:translation"]) == N
    assert len(rows["/dough/cloud"]["Points3D:positions"]) == N
    first = frame(0, np.random.default_rng(0))
    rgb = np.asarray(rows["/camera/color"]["Image:buffer"][0][0], dtype=np.uint8)
    assert np.array_equal(rgb, first.color[..., ::-1].ravel())


@pytest.mark.parametrize("compression", ["lz4", "none"])
def test_other_compressions_read_back_the_same(
    tmp_path: Path, recorded: tuple[Path, list], compression: str
) -> None:
    ctx = context(tmp_path)
    drive(Recorder(RecorderParams(name="recorder", compression=compression), ctx), ctx, N)
    got, want = read_recording(tmp_path / "recording.mcap"), read_recording(recorded[0])
    assert [asdict(r) for r in got.records] == [asdict(r) for r in want.records]
    assert all(
        np.array_equal(a.color, b.color) for a, b in zip(got.frames, want.frames, strict=True)
    )


def test_unknown_compression_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="compression 'gzip' unknown"):
        Recorder(RecorderParams(name="recorder", compression="gzip"), context(tmp_path))


# ---------------------------------------------------------------- partial reads, MCAP index
def test_partial_reads_of_cut_files_match_the_full_read(recorded: tuple[Path, list]) -> None:
    path, _ = recorded
    data = path.read_bytes()
    cut = path.parent / "cut_partial.mcap"
    for n in np.linspace(len(data) // 4, len(data) - 1, 7).astype(int):
        cut.write_bytes(data[:n])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RecordingWarning)
            full = read_recording(cut)
            replay = read_recording(cut, observations=False)
            records = read_recording(cut, frames=False, observations=False)
        assert [asdict(r) for r in records.records] == [asdict(r) for r in full.records]
        assert [f.index for f in replay.frames] == [f.index for f in full.frames]
        assert not replay.observations and records.complete == full.complete


def test_summary_and_indexes_are_valid_mcap(recorded: tuple[Path, list]) -> None:
    """mcap's own seeking reader finds every message through the chunk and message
    indexes, and the statistics count them."""
    from mcap.reader import make_reader

    with open(recorded[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        every = list(reader.iter_messages())
        plans = list(reader.iter_messages(topics=[Topic.PLAN]))
    assert summary.statistics.message_count == len(every)
    assert summary.statistics.chunk_count == len(summary.chunk_indexes)
    assert len(plans) == N and [m.sequence for _, _, m in plans] == list(range(N))
    times = [m.log_time for _, _, m in every]
    assert summary.statistics.message_start_time == min(times)
    assert summary.statistics.message_end_time == max(times)


def test_images_serialize_canonically_without_copies() -> None:
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    from dough_framework.recording import foxglove as fx

    rng = np.random.default_rng(3)
    color = rng.integers(0, 256, (6, 7, 3), dtype=np.uint8)
    depth = rng.integers(0, 5000, (6, 7), dtype=np.uint16)
    for (msg, pixels), image in (
        (fx.color_image(color, 42), color),
        (fx.depth_image(depth, 7), depth),
    ):
        data = b"".join(fx.serialized_image(msg, pixels))
        whole = RawImage()
        whole.CopyFrom(msg)
        whole.data = pixels.tobytes()
        assert data == whole.SerializeToString()
        back, view = fx.split_raw_image(memoryview(data))
        assert back.timestamp == msg.timestamp and back.data == b""
        assert np.array_equal(fx.image_from_message(back, view), image)
        with pytest.raises(ValueError, match="ends inside"):
            fx.split_raw_image(memoryview(data)[:-3])


def test_camera_quaternion_is_scipys_bit_for_bit() -> None:
    """The FrameTransform's quaternion equals scipy's Rotation.from_matrix(m).as_quat()
    exactly: on random rotations (every branch of the largest-term choice), on slightly
    non-orthonormal ones (the SVD path), on the rigs' own matrices; a mirror is refused."""
    from scipy.spatial.transform import Rotation

    from dough_framework.recording.foxglove import quaternion
    from dough_framework.sim.camera import CameraParams, mount_extrinsic

    rng = np.random.default_rng(5)
    mats = list(Rotation.random(400, random_state=1).as_matrix())
    mats += [m + rng.normal(0.0, 1e-6, (3, 3)) for m in mats[:100]]
    mats += [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    mats.append(mount_extrinsic(CameraParams())[:3, :3])
    hand_eye = [
        [0.08870469, -0.9955393, -0.03213995],
        [-0.99605734, -0.08862224, -0.0039837],
        [0.00111761, 0.03236661, -0.99947544],
    ]  # the original rig's (not orthonormal)
    mats.append(np.array(hand_eye))
    branches = set()
    for m in mats:
        assert np.array_equal(quaternion(m), Rotation.from_matrix(m).as_quat())
        branches.add(int(np.argmax([m[0, 0], m[1, 1], m[2, 2], np.trace(m)])))
    assert branches == {0, 1, 2, 3}
    with pytest.raises(ValueError, match="determinant"):
        quaternion(np.diag([1.0, 1.0, -1.0]))
