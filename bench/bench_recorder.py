"""Bench: where the recorder's CPU goes per iteration, and what other compressions of
the frame chunk would cost (numbers, no asserts).

    .venv/bin/python bench/bench_recorder.py [--rolls 44] [--repeat 5] [--small]

1. Runs an episode with the recorder and keeps what its hooks saw; writes the same
   recording again with :class:`RecordingWriter` in the recorder's order of calls
   (checked: the bytes equal the recorder's file) and prints the writer's thread CPU
   per iteration, by call, with the shares of zstd, JSON encoding, CRC32 and file
   writes (a ``cProfile`` pass over the same calls).
2. Compresses the recording's frame chunks (colour, depth, calibration, transform)
   with other settings that any zstd or lz4 reader decodes: CPU per chunk (with the
   CRC32 the writer computes) and size. These change the file bytes, never the
   decoded messages.
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import pstats
import statistics
import tempfile
import time
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import lz4.frame
import zstandard
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from dough_framework import hookimpl
from dough_framework.app import compose_config
from dough_framework.context import RunContext
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.recording.writer import ZSTD_LEVEL, RecordingWriter
from dough_framework.types import Frame, IterationRecord, Metrics, Observation, Target

SMALL = ["+resolution=qvga"]  # conf/resolution/qvga.yaml
#: cProfile entries (file or "~", function name) -> the share printed for them.
SHARES = {
    ("~", "<method 'compress' of 'zstandard.backend_c.ZstdCompressor' objects>"): "zstd",
    ("encoder.py", "iterencode"): "JSON encoding",
    ("~", "<built-in method zlib.crc32>"): "CRC32",
    ("~", "<method 'write' of '_io.BufferedWriter' objects>"): "file writes",
    ("~", "<method 'flush' of '_io.BufferedWriter' objects>"): "file writes",
    ("~", "<cvtColor>"): "BGR to RGB",
}


class Collector:
    """Keeps what the recorder's hooks get, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []
        self.ctx: RunContext | None = None

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: RunContext) -> None:
        self.ctx = ctx
        self.calls.append(("frame", frame))

    @hookimpl
    def dough_run_start(self, ctx: RunContext, target: Target) -> None:
        self.calls.append(("target", target))

    @hookimpl
    def dough_after_evaluate(
        self, observation: Observation, metrics: Metrics, target: Target, ctx: RunContext
    ) -> None:
        self.calls.append(("observation", observation))

    @hookimpl
    def dough_iteration_end(self, record: IterationRecord, ctx: RunContext) -> None:
        self.calls.append(("record", record))


def rewrite(seen: Collector, path: Path, stop_reason: str) -> dict[str, float]:
    """Write the recording of ``seen`` to ``path`` as the recorder does; thread CPU
    seconds by call."""
    assert seen.ctx is not None
    spent: dict[str, float] = collections.defaultdict(float)

    def timed(name: str, call: Callable[..., None], *args: Any) -> None:
        t0 = time.thread_time()
        call(*args)
        spent[name] += time.thread_time() - t0

    writer = RecordingWriter(path)
    writer.write_run(seen.ctx.seed, seen.ctx.config, list(seen.ctx.plugin_versions))
    frame: Frame | None = None
    records = 0
    for kind, value in seen.calls:
        if kind == "frame":
            frame = value
            timed("write_frame", writer.write_frame, value)
            timed("end_chunk (frame)", writer.end_chunk)
        elif kind == "target":
            timed("write_target", writer.write_target, value, frame.stamp if frame else 0.0)
        elif kind == "observation":
            timed("write_observation", writer.write_observation, value)
        else:
            records += 1
            timed("write_record", writer.write_record, value, frame.index if frame else None)
            if value.roll is not None:
                timed("write_roll", writer.write_roll, value, value.roll)
            timed("end_chunk (records)", writer.end_chunk)
    writer.close(stop_reason, records)
    return spent


def frame_chunks(path: Path) -> list[bytes]:
    """The uncompressed content of every chunk of ``path`` over 100 kB: the frames
    (the run header and the records take a few kB)."""
    out = []
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk) and record.uncompressed_size > 100_000:
                out.append(zstandard.ZstdDecompressor().decompress(record.data))
    return out


def compressions() -> dict[str, Callable[[bytes], bytes]]:
    """The compressions of a frame chunk to compare, by name."""

    def level_with(hash_log: int) -> Callable[[bytes], bytes]:
        params = zstandard.ZstdCompressionParameters.from_level(
            ZSTD_LEVEL, hash_log=hash_log, write_checksum=1
        )
        return zstandard.ZstdCompressor(compression_params=params).compress

    def none(data: bytes) -> bytes:
        zlib.crc32(data)  # the chunk CRC of an uncompressed chunk
        return data

    level = zstandard.ZstdCompressor(level=ZSTD_LEVEL, write_checksum=True).compress
    return {
        f"zstd level {ZSTD_LEVEL} (the writer's)": level,
        **{f"zstd level {ZSTD_LEVEL}, hash_log {n} (not 14)": level_with(n) for n in (12, 10, 8)},
        "lz4 frame": lambda data: lz4.frame.compress(data, content_checksum=True),
        "none": none,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rolls", type=int, default=44)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--small", action="store_true", help="320 x 240 camera")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    pm = build_plugin_manager()
    overrides = [f"max_rolls={args.rolls}", "t_max=1e9", "iou_min=1.0"]
    config = dict(compose_config([*overrides, *(SMALL if args.small else [])], pm))
    config["observers"] = {"recorder": {"name": "recorder"}}
    seen = Collector()
    with tempfile.TemporaryDirectory(prefix="dough-bench-") as tmp:
        pm.register(seen)
        result = run_episode(config, Path(tmp) / "run", pm)
        pm.unregister(seen)
        recorded = Path(tmp) / "run" / "recording.mcap"
        again = Path(tmp) / "again.mcap"
        runs = [rewrite(seen, again, result.stop_reason) for _ in range(args.repeat)]
        same = again.read_bytes() == recorded.read_bytes()
        profile = cProfile.Profile(time.thread_time)
        profile.runcall(rewrite, seen, again, result.stop_reason)
        chunks = frame_chunks(recorded)
    n = len(result.records)
    per_call = {name: statistics.median(run[name] for run in runs) / n for name in runs[0]}
    total = sum(per_call.values())
    print(f"{n} iterations, {len(chunks)} frame chunks of {len(chunks[0]) / 1e3:.0f} kB")
    print(f"writer, thread CPU       {total * 1e3:6.2f} ms/iteration (bytes as recorded: {same})")
    for name, value in per_call.items():
        print(f"  {name:22s} {value * 1e3:6.3f} ms")
    stats: dict[tuple[str, int, str], tuple[Any, ...]] = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    shares: dict[str, float] = collections.defaultdict(float)
    for (file, _, function), (_, _, tottime, *_rest) in stats.items():
        for (where, name), share in SHARES.items():
            if function == name and (where == "~" or file.endswith(where)):
                shares[share] += tottime
    print("of which (C calls, timed by a cProfile pass):")
    for share, value in shares.items():
        print(f"  {share:22s} {value / n * 1e3:6.3f} ms ({100 * value / n / total:4.1f} %)")
    rest = total - sum(shares.values()) / n
    print(f"  {'the rest (Python)':22s} {rest * 1e3:6.3f} ms ({100 * rest / total:4.1f} %)")
    print("frame chunk, compressed + CRC32 of what is written (changes the file bytes):")
    for name, compress in compressions().items():
        times, sizes = [], []
        for _ in range(args.repeat):
            for data in chunks:
                t0 = time.thread_time()
                packed = compress(data)
                zlib.crc32(packed)  # the data section CRC
                times.append(time.thread_time() - t0)
                sizes.append(len(packed))
        size = statistics.median(sizes)
        print(
            f"  {name:37s} {statistics.median(times) * 1e3:5.2f} ms, {size / 1e3:6.1f} kB "
            f"({100 * size / len(chunks[0]):.0f} %)"
        )


if __name__ == "__main__":
    main()
