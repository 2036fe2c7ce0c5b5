"""A small chunked MCAP writer: chunks end where the caller says, each compressed at
the level the caller picks (the ``mcap`` package's writer compresses every chunk with
zstd's default level 3 and copies each message several times).

Schemas, channels and metadata go to the data section outside chunks (and again to the
summary), so a reader learns every channel without decompressing anything; each chunk
is followed by its message indexes, so a sequential reader knows a chunk's channels
before it decides to decompress it. The output is a standard MCAP file with a chunk
index, statistics and summary offsets. Compressed chunks are checked by the
compressor's own content checksum (xxHash, several times faster than CRC32 on a
megabyte frame) and leave the MCAP CRC at 0 ("not computed", as the format allows);
uncompressed chunks and the summary carry CRC32s, and the DataEnd record the CRC32 of the
whole data section (cheap over compressed bytes; it lets a reader that skips chunks
notice damage in them).
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from typing import IO

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_CHUNK = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc
#: Compression names of MCAP chunks this writer makes.
COMPRESSIONS = ("zstd", "lz4", "none")


class ChunkWriter:
    """Writes one MCAP file to ``stream``; :meth:`end_chunk` closes the chunk in
    progress, compressed with ``compression`` (``zstd`` at ``level``, ``lz4``, ``none``).
    """

    def __init__(self, stream: IO[bytes], compression: str = "zstd", level: int = 3) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression {compression!r} is not one of {COMPRESSIONS}")
        self._stream = stream
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=level, write_checksum=True)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._start_time: int | None = None
        self._end_time = 0
        self._crc = 0  # of the data section so far (DataEnd's data_section_crc)
        self._reset_chunk()

    def _reset_chunk(self) -> None:
        self._pieces: list[bytes | memoryview] = []
        self._size = 0
        self._indexes: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = -1
        self._chunk_end = 0

    def _out(self, data: bytes) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self._stream.write(data)

    def _record(self, record: McapRecord) -> int:
        """Write one record outside chunks; returns its length in bytes."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._out(data)
        return len(data)

    def start(self, profile: str, library: str) -> None:
        self._out(MAGIC)
        self._record(Header(profile=profile, library=library))

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata={},
            schema_id=schema_id,
        )
        self._channels.append(channel)
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        length = self._record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        data: bytes | list[bytes | memoryview],
        publish_time: int,
        sequence: int,
    ) -> None:
        """Append a message to the chunk in progress (``data`` may come in pieces; they
        are not copied until the chunk is compressed)."""
        pieces = [data] if isinstance(data, bytes) else data
        size = sum(memoryview(p).nbytes for p in pieces)
        self._indexes.setdefault(channel_id, []).append((log_time, self._size))
        head = _MESSAGE.pack(
            Opcode.MESSAGE, 22 + size, channel_id, sequence, log_time, publish_time
        )
        self._pieces += (head, *pieces)
        self._size += len(head) + size
        self._counts[channel_id] += 1
        self._chunk_start = log_time if self._chunk_start < 0 else min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)

    def _compress(self, data: bytes) -> tuple[str, bytes]:
        if self._compression == "zstd":
            return "zstd", self._zstd.compress(data)
        if self._compression == "lz4":
            return "lz4", lz4.frame.compress(data, content_checksum=True)
        return "", data

    def end_chunk(self) -> None:
        """Compress the chunk in progress and write it with its message indexes
        (nothing happens without messages)."""
        if not self._pieces:
            return
        data = b"".join(self._pieces)
        compression, packed = self._compress(data)
        name = compression.encode()
        head = _CHUNK.pack(
            Opcode.CHUNK,
            8 * 3 + 4 + 4 + len(name) + 8 + len(packed),
            self._chunk_start,
            self._chunk_end,
            len(data),
            0 if compression else zlib.crc32(data),  # 0: no CRC (the frame checksum is)
        )
        offset = self._stream.tell()
        self._out(head + struct.pack("<I", len(name)) + name + struct.pack("<Q", len(packed)))
        self._out(packed)
        index_start = self._stream.tell()
        offsets: dict[int, int] = {}
        for channel_id, entries in sorted(self._indexes.items()):
            offsets[channel_id] = self._stream.tell()
            self._record(MessageIndex(channel_id=channel_id, records=entries))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                chunk_start_offset=offset,
                chunk_length=index_start - offset,
                message_index_offsets=offsets,
                message_index_length=self._stream.tell() - index_start,
                compression=compression,
                compressed_size=len(packed),
                uncompressed_size=len(data),
            )
        )
        start = self._chunk_start if self._start_time is None else self._start_time
        self._start_time = min(start, self._chunk_start)
        self._end_time = max(self._end_time, self._chunk_end)
        self._reset_chunk()

    def finish(self) -> None:
        """End the last chunk and write the summary and footer (the stream stays open)."""
        self.end_chunk()
        self._record(DataEnd(data_section_crc=self._crc))
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []
        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(sorted(self._counts.items())),
            chunk_count=len(self._chunk_indexes),
            message_count=sum(self._counts.values()),
            message_end_time=self._end_time,
            message_start_time=self._start_time or 0,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        groups: list[tuple[Opcode, list[McapRecord]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        for opcode, records in groups:
            group_start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + group_start,
                    group_length=builder.count - group_start,
                )
            )
        offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._stream.write(summary)
        self._record(
            Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc)
        )
        self._stream.write(MAGIC)
