"""A recording with damaged bytes keeps every iteration before the damage, says where it
is, and never hands back altered data; a records-only read (``dough report``) notices
damage in the frame chunks it skips."""

from __future__ import annotations

import re
import struct
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from dough_framework.plugins.observers.recorder import Recorder, RecorderParams
from mcap.reader import make_reader
from record_samples import context, drive

from dough_framework.errors import RecordingError
from dough_framework.recording.format import Topic
from dough_framework.recording.reader import Recording, RecordingWarning, read_recording

N = 5
FLIPS = 60  # seeded single-bit flips at uniformly drawn offsets (and at the structure)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list, Recording]:
    folder = tmp_path_factory.mktemp("damage")
    ctx = context(folder)
    records = drive(Recorder(RecorderParams(name="recorder"), ctx), ctx, N)
    path = folder / "recording.mcap"
    return path, records, read_recording(path)


def chunks(path: Path) -> list[tuple[int, int, bool]]:
    """(start, end, holds a plan) of every chunk, from the file's own index."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    plan = next(c.id for c in summary.channels.values() if c.topic == Topic.PLAN)
    return [
        (
            i.chunk_start_offset,
            i.chunk_start_offset + i.chunk_length,
            plan in i.message_index_offsets,
        )
        for i in summary.chunk_indexes
    ]


def read_flipped(path: Path, offset: int, bit: int, full: bool) -> tuple[Recording, list[str]]:
    data = bytearray(path.read_bytes())
    data[offset] ^= 1 << bit
    bad = path.with_name("flipped.mcap")
    bad.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = read_recording(bad, frames=full, observations=full)
    return rec, [str(w.message) for w in caught if issubclass(w.category, RecordingWarning)]


@pytest.mark.parametrize("full", [True, False], ids=["full_read", "records_only"])
def test_a_flipped_bit_anywhere_keeps_what_came_before(
    recorded: tuple[Path, list, Recording], full: bool
) -> None:
    path, records, clean = recorded
    spans = chunks(path)
    size = path.stat().st_size
    rng = np.random.default_rng(13)
    offsets = list(rng.integers(0, size, FLIPS))  # mostly image bytes: most of the file
    offsets += [o for s in spans for o in rng.integers(s[0], s[0] + 60, 3)]  # chunk heads
    offsets += list(rng.integers(0, spans[0][0], 20))  # header, schemas, channels
    offsets += list(rng.integers(spans[-1][1], size, 20))  # indexes, summary, footer
    salvaged = 0
    for offset, bit in zip(offsets, rng.integers(0, 8, len(offsets)), strict=True):
        chunk = next((s for s in spans if s[0] <= offset < s[1]), None)
        try:
            rec, notes = read_flipped(path, int(offset), int(bit), full)
        except RecordingError as exc:  # the header, schemas, channels or the run header
            assert chunk is None or chunk == spans[0], f"byte {offset}: {exc}"
            assert str(exc).startswith(str(path.with_name("flipped.mcap"))) and "\n" not in str(exc)
            continue
        assert notes, f"a flip at byte {offset} went unnoticed"
        kept = [asdict(r) for r in rec.records]
        assert kept == [asdict(r) for r in records[: len(kept)]], f"byte {offset}"
        for got in rec.frames:
            want = clean.frame(got.index)
            assert want is not None and np.array_equal(got.color, want.color)
            assert got.depth is not None and np.array_equal(got.depth, want.depth)
        if chunk is not None:  # damage in a chunk: named by its offset, the rest dropped
            assert any(f"damaged at byte {chunk[0]} " in n for n in notes), notes
            before = sum(1 for s in spans if s[2] and s[1] <= chunk[0])
            assert len(rec.records) == before and not rec.complete
            if full:
                assert [f.index for f in rec.frames] == list(range(before))
            salvaged += 1
        else:  # outside every chunk: what is read checks out, and the damage is named
            assert any(re.search(r"byte \d+", n) for n in notes), notes
    assert salvaged >= FLIPS // 2  # frames are most of the file


def test_records_only_read_skips_frame_chunks_unless_the_data_crc_fails(
    tmp_path: Path, recorded: tuple[Path, list, Recording]
) -> None:
    """With the data section CRC zeroed (as in files written before it existed) a
    records-only read of a file whose every frame chunk is damaged reads all records:
    it never decompressed a frame. With the CRC it notices the first damaged chunk."""
    path, records, _ = recorded
    data = bytearray(path.read_bytes())
    spans = chunks(path)
    frame_chunks = [s for s in spans[1:] if not s[2] and s != spans[-1]]
    assert len(frame_chunks) == N
    for start, end, _ in frame_chunks:
        middle = (start + end) // 2
        data[middle : middle + 64] = bytes(b ^ 0x5A for b in data[middle : middle + 64])
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.warns(RecordingWarning, match=f"damaged at byte {frame_chunks[0][0]} "):
        rec = read_recording(damaged, frames=False, observations=False)
    assert not rec.records and not rec.complete
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)  # footer
    assert data[summary_start - 13] == 0x0F  # the DataEnd record just before the summary
    data[summary_start - 4 : summary_start] = bytes(4)  # its data_section_crc = 0
    damaged.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordingWarning)
        rec = read_recording(damaged, frames=False, observations=False)
    assert [asdict(r) for r in rec.records] == [asdict(r) for r in records] and rec.complete


def test_a_damaged_fixture_replays_the_iterations_before_the_damage(tmp_path: Path) -> None:
    """`dough replay --check` of a real run with one flipped bit in a middle frame chunk:
    the iterations before it replay without divergence, with the damage named."""
    from dough_framework.workflows.replay import check_replay

    fixture = Path(__file__).resolve().parents[1] / "recordings/play_doh_dcd_current_disabled.mcap"
    spans = chunks(fixture)
    frame_chunks = [s for s in spans[1:-1] if not s[2]]
    start, end, _ = frame_chunks[len(frame_chunks) // 2]
    data = bytearray(fixture.read_bytes())
    data[(start + end) // 2] ^= 0x10
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.warns(RecordingWarning, match=f"damaged at byte {start} "):
        report = check_replay(damaged)
    before = sum(1 for s in spans if s[2] and s[1] <= start)
    assert len(report.recording.records) == before >= 1
    assert not report.divergences, "\n".join(map(str, report.divergences))
