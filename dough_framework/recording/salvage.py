"""Scanning a recording's MCAP records so that a cut file keeps what is complete.

:func:`scan` yields the header, metadata, channels, footer and messages of a file in
file order; a file cut by a killed writer ends after its last complete chunk with a note.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, MessageIndex
from mcap.stream_reader import StreamReader

from dough_framework.errors import RecordingError


@dataclass(frozen=True)
class Msg:
    """One message: its topic, log time and payload (a view into the chunk)."""

    topic: str
    log_time: int
    data: memoryview


class _ChunkReader:
    """Decompresses and checks chunks and splits them into messages without copying."""

    def __init__(self, channels: dict[int, Channel]) -> None:
        self.channels = channels
        self._zstd = zstandard.ZstdDecompressor()

    def data(self, chunk: Chunk) -> bytes:
        if chunk.compression == "zstd":
            data = self._zstd.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise ValueError(f"chunk compression {chunk.compression!r} is unknown")
        if len(data) != chunk.uncompressed_size:
            raise ValueError(f"chunk of {len(data)} bytes, {chunk.uncompressed_size} declared")
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        return data

    def messages(self, chunk: Chunk, topics: frozenset[str] | None) -> list[Msg | Channel]:
        """The channels and messages of ``chunk`` (only those on ``topics`` if given)."""
        data = self.data(chunk)
        view = memoryview(data)
        out: list[Msg | Channel] = []
        pos = 0
        while pos < len(data):
            opcode, length = _RECORD.unpack_from(data, pos)
            body, pos = pos + _RECORD.size, pos + _RECORD.size + length
            if pos > len(data):
                raise ValueError("a record runs past the end of its chunk")
            if opcode == Opcode.CHANNEL:
                channel = Channel.read(ReadDataStream(io.BytesIO(data[body:pos])))
                self.channels[channel.id] = channel
                out.append(channel)
            elif opcode == Opcode.MESSAGE:
                channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, body)
                known = self.channels.get(channel_id)
                if known is None:
                    raise RecordingError(f"message on undeclared channel {channel_id}")
                if topics is None or known.topic in topics:
                    out.append(Msg(known.topic, log_time, view[body + _MESSAGE_HEAD.size : pos]))
        return out

    def needed(self, channel_ids: set[int], topics: frozenset[str] | None) -> bool:
        """Whether a chunk whose message indexes name ``channel_ids`` holds any of
        ``topics`` (True when unsure: no index seen, or a channel not yet declared)."""
        if topics is None or not channel_ids:
            return True
        return any(i not in self.channels or self.channels[i].topic in topics for i in channel_ids)


_RECORD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


def scan(path: Path, issues: list[str], topics: frozenset[str] | None) -> Iterator[Any]:
    """The header, metadata, channels, footer and messages (:class:`Msg`, only those on
    ``topics`` if given) of ``path`` in file order. A chunk is decompressed only when its
    message indexes (written after it) name a wanted channel, or are missing. A cut file
    ends the iteration after its last complete chunk with a note in ``issues``."""
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open recording: {exc.strerror}") from None
    with stream:
        size = os.fstat(stream.fileno()).st_size
        # chunks are checked against their CRC when decompressed (the stream-wide CRC
        # is not written, so the reader's own validation would only cost time)
        records = StreamReader(stream, emit_chunks=True, record_size_limit=size).records
        chunks = _ChunkReader({})
        pending: Chunk | None = None
        indexed: set[int] = set()
        while True:
            try:
                record = next(records, None)
                if isinstance(record, MessageIndex):
                    indexed.add(record.channel_id)
                    continue
                inner = (
                    chunks.messages(pending, topics)
                    if pending is not None and chunks.needed(indexed, topics)
                    else []
                )
            except InvalidMagic:
                raise RecordingError(
                    f"{path}: not an MCAP file (bad magic bytes); give a .mcap recording"
                ) from None
            except (EndOfFile, struct.error, RecordLengthLimitExceeded):
                # a record running past the end of the file: the writer was stopped
                if stream.tell() <= 8:
                    raise RecordingError(f"{path}: empty or not an MCAP file") from None
                issues.append(
                    f"file is truncated after byte {stream.tell()} (the run did not finish); "
                    "every complete iteration before it is kept"
                )
                record, inner = None, []
                if pending is not None and chunks.needed(indexed, topics):
                    inner = _last_chunk(path, chunks, pending, topics)
            except RecordingError as exc:
                raise RecordingError(f"{path}: {exc}") from None
            except Exception as exc:  # anything the MCAP parser raises on bad bytes
                raise RecordingError(
                    f"{path}: corrupt recording near byte {stream.tell()}: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            yield from inner
            pending = None
            if record is None:
                return
            if isinstance(record, Chunk):
                pending, indexed = record, set()
            elif isinstance(record, Message):  # a message outside chunks
                channel = chunks.channels.get(record.channel_id)
                if channel is None:
                    raise RecordingError(
                        f"{path}: message on undeclared channel {record.channel_id}"
                    )
                if topics is None or channel.topic in topics:
                    yield Msg(channel.topic, record.log_time, memoryview(record.data))
            else:
                if isinstance(record, Channel):
                    chunks.channels[record.id] = record
                yield record


def _last_chunk(
    path: Path, chunks: _ChunkReader, chunk: Chunk, topics: frozenset[str] | None
) -> list[Msg | Channel]:
    """The messages of the complete chunk before the cut of a truncated file."""
    try:
        return chunks.messages(chunk, topics)
    except Exception as exc:
        raise RecordingError(f"{path}: corrupt recording: {type(exc).__name__}: {exc}") from None
