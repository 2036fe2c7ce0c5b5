"""Scanning a recording's MCAP records so that a cut or damaged file keeps what is sound.

:func:`scan` walks the top-level records of a file and returns its header, metadata,
channels and messages in file order. Chunks are decompressed only when their message
indexes name a wanted channel (or are missing, as after the last chunk of a killed run)
and are checked when decompressed (the compressor's content checksum, or the MCAP CRC
of an uncompressed chunk). The data section's CRC (in the DataEnd record) covers every
byte before it, the chunks that were skipped included: on a mismatch the file is scanned
again with every chunk decompressed, which finds a damaged chunk. A file cut by a killed
writer, or damaged (a chunk that fails its check, a record that does not parse), ends
after the last sound chunk before the cut or the damage, with a note naming the byte
offset; the summary is not needed and only checked against its CRC.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Header, Metadata

from dough_framework.errors import RecordingError

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, CRC
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, offsets start, CRC
#: What a dough_framework writer puts in the data section (anything else is damage).
_DATA_OPCODES = frozenset(
    {
        Opcode.SCHEMA,
        Opcode.CHANNEL,
        Opcode.METADATA,
        Opcode.CHUNK,
        Opcode.MESSAGE_INDEX,
        Opcode.MESSAGE,
        Opcode.DATA_END,
    }
)


#: What a message keeps of its payload (a view into the chunk), given its topic.
Payload = Callable[[str, memoryview], Any]


@dataclass(frozen=True)
class Msg:
    """One message: its topic, log time and payload (a view into the chunk, or what
    the scan's ``payload`` made of it)."""

    topic: str
    log_time: int
    data: Any


@dataclass
class Scan:
    """What :func:`scan` found: ``items`` (Header, Metadata, Channel, :class:`Msg`) in
    file order; ``finished`` when the data section ended as written (DataEnd reached,
    nothing damaged); ``issues`` what was lost or is suspect, one line each."""

    items: list[Any] = field(default_factory=list)
    finished: bool = False
    issues: list[str] = field(default_factory=list)


class _Damage(Exception):
    """Bytes at ``offset`` are not what the writer wrote."""

    def __init__(self, offset: int, what: str) -> None:
        super().__init__(what)
        self.offset = offset


class _Chunks:
    """Decompresses and checks chunks and splits them into messages without copying
    (each message's payload goes through ``payload``)."""

    def __init__(self, payload: Payload) -> None:
        self.channels: dict[int, Channel] = {}
        self._zstd = zstandard.ZstdDecompressor()
        self._payload = payload

    def _data(self, body: memoryview) -> bytes | memoryview:
        _, _, size, crc = _CHUNK_HEAD.unpack_from(body)
        pos = _CHUNK_HEAD.size
        (name_len,) = struct.unpack_from("<I", body, pos)
        compression = bytes(body[pos + 4 : pos + 4 + name_len]).decode()
        pos += 4 + name_len
        (packed_len,) = struct.unpack_from("<Q", body, pos)
        if pos + 8 + packed_len != len(body):
            raise ValueError("chunk sizes do not add up")
        packed = body[pos + 8 :]
        data: bytes | memoryview
        if compression == "zstd":
            data = self._zstd.decompress(packed, max_output_size=size)
        elif compression == "lz4":
            data = lz4.frame.decompress(packed)
        elif compression == "":
            data = packed
        else:
            raise ValueError(f"chunk compression {compression!r} is unknown")
        if len(data) != size:
            raise ValueError(f"chunk of {len(data)} bytes, {size} declared")
        if crc and zlib.crc32(data) != crc:
            raise ValueError("chunk CRC mismatch")
        return data

    def messages(self, body: memoryview, topics: frozenset[str] | None) -> list[Msg | Channel]:
        """The channels and messages of a chunk (only those on ``topics`` if given);
        raises on any check that fails."""
        data = self._data(body)
        view = memoryview(data)
        out: list[Msg | Channel] = []
        times: list[int] = []
        pos = 0
        while pos < len(view):
            opcode, length = _RECORD.unpack_from(view, pos)
            start, pos = pos + _RECORD.size, pos + _RECORD.size + length
            if pos > len(view):
                raise ValueError("a record runs past the end of its chunk")
            if opcode == Opcode.CHANNEL:
                out.append(self.channel(view[start:pos]))
            elif opcode == Opcode.MESSAGE:
                times.append(_MESSAGE_HEAD.unpack_from(view, start)[2])
                out += self.message(view[start:pos], topics)
        if times and _CHUNK_HEAD.unpack_from(body)[:2] != (min(times), max(times)):
            raise ValueError("chunk start and end times are not those of its messages")
        return out

    def channel(self, body: memoryview) -> Channel:
        channel = Channel.read(ReadDataStream(io.BytesIO(body)))
        self.channels[channel.id] = channel
        return channel

    def message(self, body: memoryview, topics: frozenset[str] | None) -> list[Msg]:
        channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(body)
        known = self.channels.get(channel_id)
        if known is None:
            raise ValueError(f"message on undeclared channel {channel_id}")
        if topics is not None and known.topic not in topics:
            return []
        return [Msg(known.topic, log_time, self._payload(known.topic, body[_MESSAGE_HEAD.size :]))]

    def needed(self, channel_ids: set[int], topics: frozenset[str] | None) -> bool:
        """Whether a chunk whose message indexes name ``channel_ids`` holds any of
        ``topics`` (True when unsure: no index seen, or a channel not yet declared)."""
        if topics is None or not channel_ids:
            return True
        return any(i not in self.channels or self.channels[i].topic in topics for i in channel_ids)


def _read(cls: Callable[[ReadDataStream], Any], body: memoryview) -> Any:
    return cls(ReadDataStream(io.BytesIO(body)))


def scan(path: Path, topics: frozenset[str] | None, payload: Payload) -> Scan:
    """Everything sound in ``path`` (only messages on ``topics`` if given); raises
    :class:`RecordingError` for a file that cannot be opened or is not an MCAP file.
    ``payload`` is applied to each message as its chunk is split: what it keeps instead
    of the view lets the chunk's memory go before the next chunk is decompressed."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open recording: {exc.strerror}") from None
    if len(data) <= len(MAGIC):
        raise RecordingError(f"{path}: empty or not an MCAP file")
    if not data.startswith(MAGIC):
        raise RecordingError(f"{path}: not an MCAP file (bad magic bytes); give a .mcap recording")
    view = memoryview(data)
    found = _scan(view, topics, payload, trust_indexes=True)
    if found is None:  # data CRC mismatch after skipping chunks: look into every chunk
        found = _scan(view, topics, payload, trust_indexes=False)
        assert found is not None
    return found


def _footer(view: memoryview) -> tuple[int, int] | None:
    """(summary start, summary CRC) when the file ends with a footer and magic."""
    at = len(view) - len(MAGIC) - _FOOTER.size
    if at < len(MAGIC) or bytes(view[-len(MAGIC) :]) != MAGIC:
        return None
    opcode, length, summary_start, _, crc = _FOOTER.unpack_from(view, at)
    if opcode != Opcode.FOOTER or length != _FOOTER.size - _RECORD.size:
        return None
    return summary_start, crc


def _scan(
    view: memoryview, topics: frozenset[str] | None, payload: Payload, trust_indexes: bool
) -> Scan | None:
    """One pass; None when the data CRC fails and chunks were skipped on trust of
    their message indexes (which may be the damaged bytes)."""
    out = Scan()
    chunks = _Chunks(payload)
    footer = _footer(view)
    pending: tuple[int, memoryview] | None = None  # a chunk and its offset
    indexed: set[int] = set()
    skipped = False
    pos = len(MAGIC)
    try:
        while True:
            if pos + _RECORD.size > len(view):
                raise EOFError
            opcode, length = _RECORD.unpack_from(view, pos)
            body = pos + _RECORD.size
            end = body + length
            if end > len(view):
                raise EOFError
            record = view[body:end]
            if opcode == Opcode.MESSAGE_INDEX and pending is not None:
                if length < 2:
                    raise _Damage(pos, "message index too short")
                indexed.add(struct.unpack_from("<H", record)[0])
                pos = end
                continue
            if pending is not None:
                at, chunk = pending
                pending = None
                if trust_indexes and not chunks.needed(indexed, topics):
                    skipped = True
                else:
                    try:
                        out.items += chunks.messages(chunk, topics)
                    except Exception as exc:  # anything that fails on bad bytes
                        raise _Damage(at, f"chunk: {type(exc).__name__}: {exc}") from None
            if pos == len(MAGIC):
                if opcode != Opcode.HEADER:
                    raise _Damage(pos, "no MCAP header record")
                out.items.append(_read(Header.read, record))
            elif opcode not in _DATA_OPCODES:
                raise _Damage(pos, f"record opcode {opcode:#04x} where none belongs")
            elif opcode == Opcode.CHUNK:
                pending, indexed = (pos, record), set()
            elif opcode == Opcode.CHANNEL:
                out.items.append(chunks.channel(record))
            elif opcode == Opcode.METADATA:
                out.items.append(_read(Metadata.read, record))
            elif opcode == Opcode.MESSAGE:
                out.items += chunks.message(record, topics)
            elif opcode == Opcode.DATA_END:
                (crc,) = struct.unpack_from("<I", record)
                if crc and zlib.crc32(view[:pos]) != crc:
                    if trust_indexes and skipped:
                        return None
                    out.issues.append(
                        f"data section CRC mismatch: bytes before byte {pos} are damaged "
                        "outside the chunks (every chunk read checks out and is kept)"
                    )
                out.finished = True
                _check_summary(view, pos, footer, out.issues)
                return out
            elif opcode == Opcode.MESSAGE_INDEX:
                raise _Damage(pos, "message index without a chunk before it")
            pos = end
    except EOFError:
        if footer is not None:  # a complete file: a length that runs too far is damage
            out.issues.append(_damaged(pos, "a record length runs past the end of the file"))
        else:
            out.issues.append(
                f"file is truncated after byte {pos} (the run did not finish); "
                "every complete iteration before it is kept"
            )
        if pending is not None:  # the complete chunk before the cut, without indexes
            try:
                out.items += chunks.messages(pending[1], topics)
            except Exception as exc:  # anything that fails on bad bytes
                out.issues.append(_damaged(pending[0], f"chunk: {type(exc).__name__}: {exc}"))
    except _Damage as damage:
        out.issues.append(_damaged(damage.offset, str(damage)))
    except Exception as exc:  # a record outside chunks that does not parse
        out.issues.append(_damaged(pos, f"{type(exc).__name__}: {exc}"))
    return out


def _damaged(offset: int, what: str) -> str:
    return (
        f"damaged at byte {offset} ({what}); every complete iteration before it is kept, "
        "the rest of the file is dropped"
    )


def _check_summary(
    view: memoryview, data_end: int, footer: tuple[int, int] | None, issues: list[str]
) -> None:
    """Note a summary that is cut or fails its CRC (the data before it is sound)."""
    if footer is None:
        issues.append(
            f"file is truncated or damaged in its summary after byte {data_end} (no footer); "
            "the data is complete, but viewers that seek through the index may not open it"
        )
        return
    start, crc = footer
    footer_at = len(view) - len(MAGIC) - _FOOTER.size
    if crc and not (data_end < start <= footer_at):
        issues.append(f"the footer at byte {footer_at} is damaged; the data is complete")
    elif crc and zlib.crc32(view[start : footer_at + _FOOTER.size - 4]) != crc:
        issues.append(
            f"the summary from byte {start} fails its CRC; the data is complete, "
            "but viewers that seek through the index may not open the file"
        )
