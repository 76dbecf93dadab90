"""Rebuild a finished MCAP file from an unfinished one (killed process, full disk).

The data section is scanned record by record; each complete record is kept, each
chunk is kept only if it decompresses and its CRC matches, and the scan stops at the
first truncated or corrupt record (the chunk that was being written). The kept
schemas, channels, messages, metadata and attachments are written to a new file
with a summary and footer. A kill therefore loses at most the last, open chunk.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer

from teleopit_teleop.errors import TeleopitTeleopError

MAGIC = b"\x89MCAP0\r\n"


class RepairError(TeleopitTeleopError, ValueError):
    """The file cannot be repaired (not an MCAP file, or nothing to recover)."""


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair_mcap` found.

    Attributes:
        was_finished: The input already had its footer.
        chunks_recovered: Complete chunks kept.
        messages_recovered: Messages written to the output.
        messages_orphaned: Messages dropped because their channel was lost.
        bytes_discarded: Bytes after the last usable record.
        stop_reason: Why the scan stopped (``footer``, ``truncated``, ``corrupt chunk``...).
    """

    was_finished: bool
    chunks_recovered: int
    messages_recovered: int
    messages_orphaned: int
    bytes_discarded: int
    stop_reason: str


def _read_records(data: bytes) -> tuple[list[object], int, str, bool, int]:
    """Scan the data section; returns (records, end_offset, reason, finished, chunks)."""
    pos = len(MAGIC)
    records: list[object] = []
    chunks = 0
    while True:
        if pos == len(data):
            return records, pos, "end of file without footer", False, chunks
        if pos + 9 > len(data):
            return records, pos, "truncated record header", False, chunks
        opcode, length = struct.unpack_from("<BQ", data, pos)
        body_start = pos + 9
        if body_start + length > len(data):
            return records, pos, f"truncated record (opcode 0x{opcode:02x})", False, chunks
        body = data[body_start : body_start + length]
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.HEADER:
                records.append(Header.read(stream))
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.ATTACHMENT):
                cls = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment}[
                    opcode
                ]
                records.append(cls.read(stream))
            elif opcode == Opcode.MESSAGE:
                records.append(Message.read(stream, length))
            elif opcode == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                records.extend(breakup_chunk(chunk, validate_crc=True))
                chunks += 1
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                return records, pos, "footer", True, chunks
            # message indexes, chunk indexes, statistics...: rebuilt by the writer
        except (McapError, ValueError, struct.error, UnicodeDecodeError, EOFError) as exc:
            return records, pos, f"corrupt record (opcode 0x{opcode:02x}): {exc}", False, chunks
        except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types
            return records, pos, f"corrupt record (opcode 0x{opcode:02x}): {exc}", False, chunks
        pos = body_start + length


def repair_mcap(src: str | Path, dst: str | Path, compression: str = "zstd") -> RepairReport:
    """Write a finished copy of ``src`` to ``dst`` from its complete records.

    Raises:
        RepairError: ``src`` is not an MCAP file or has no header.
    """
    data = Path(src).read_bytes()
    if not data.startswith(MAGIC):
        raise RepairError(f"{src}: not an MCAP file (bad magic)")
    records, end, reason, finished, chunks = _read_records(data)
    header = next((r for r in records if isinstance(r, Header)), None)
    if header is None:
        raise RepairError(f"{src}: no MCAP header record ({reason})")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    schema_map: dict[int, int] = {0: 0}
    channel_map: dict[int, int] = {}
    pending_channels: list[Channel] = []
    recovered = orphaned = 0
    with open(dst, "wb") as fh:
        writer = Writer(fh, compression=comp)
        writer.start(profile=header.profile, library=header.library)
        for rec in records:
            if isinstance(rec, Schema) and rec.id not in schema_map:
                schema_map[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channel_map:
                if rec.schema_id in schema_map:
                    channel_map[rec.id] = writer.register_channel(
                        rec.topic, rec.message_encoding, schema_map[rec.schema_id], rec.metadata
                    )
                else:
                    pending_channels.append(rec)
            elif isinstance(rec, Message):
                if rec.channel_id not in channel_map:
                    orphaned += 1
                    continue
                writer.add_message(channel_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                recovered += 1
            elif isinstance(rec, Metadata):
                writer.add_metadata(rec.name, rec.metadata)
            elif isinstance(rec, Attachment):
                writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
        writer.finish()
    return RepairReport(
        was_finished=finished,
        chunks_recovered=chunks,
        messages_recovered=recovered,
        messages_orphaned=orphaned,
        bytes_discarded=0 if finished else len(data) - end,
        stop_reason=reason,
    )


def repair_in_place(path: str | Path, backup_suffix: str | None = ".unfinished") -> RepairReport:
    """Repair ``path`` in place, keeping the original as ``path + backup_suffix``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".repairing")
    report = repair_mcap(path, tmp)
    if backup_suffix:
        os.replace(path, path.with_name(path.name + backup_suffix))
    os.replace(tmp, path)
    return report
