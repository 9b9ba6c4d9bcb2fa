"""An MCAP reader that survives damage. Pure Python (struct, zlib, zstd, lz4), no rclpy.

The MCAP format (https://mcap.dev/spec): the magic ``\\x89MCAP0\\r\\n``, then records (opcode
uint8, content length uint64 little-endian, content), the data section ending with a DataEnd
record, an optional summary section, a Footer and the magic again. Chunks hold compressed runs
of Schema, Channel and Message records.

:func:`scan_mcap` reads a file record by record from the start and keeps everything that is
intact. Where the file breaks it records a :class:`~hlrf_bag.errors.Damage` (the file, the byte
at which the broken record starts, and what is wrong) and then:

* a chunk whose own content is bad (decompression fails, sizes or CRC disagree, an inner record
  runs over) is skipped: its messages are counted as lost (from the MessageIndex records that
  follow it), the records around it are still read; without a CRC, the messages of that chunk
  before its broken inner record are kept;
* a record whose framing is broken (it runs past the end of the file: a truncated file, or an
  opcode that no MCAP writer uses) ends the linear scan. When the file still has an intact
  summary (a corrupted middle, not a truncation), the scan resumes at the next chunk that the
  summary's chunk index lists after the break.

A file that was never closed (a recorder killed mid-recording) has no DataEnd, summary or
footer; its complete chunks read normally and the partial last one is reported as truncated.
``McapScan.expected_messages`` is the message count the summary's Statistics record promises
(None when there is no intact summary), so a caller can say how many messages were lost.
The whole file is read into memory (bags of this project are a few MB).
"""

from __future__ import annotations

import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from .errors import BagFormatError, BagNotFound, Damage

if sys.version_info >= (3, 14):  # pragma: no cover
    from compression import zstd
else:
    from backports import zstd

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

OPCODE_NAMES = {
    OP_HEADER: "Header",
    OP_FOOTER: "Footer",
    OP_SCHEMA: "Schema",
    OP_CHANNEL: "Channel",
    OP_MESSAGE: "Message",
    OP_CHUNK: "Chunk",
    OP_MESSAGE_INDEX: "MessageIndex",
    OP_CHUNK_INDEX: "ChunkIndex",
    OP_ATTACHMENT: "Attachment",
    OP_ATTACHMENT_INDEX: "AttachmentIndex",
    OP_STATISTICS: "Statistics",
    OP_METADATA: "Metadata",
    OP_METADATA_INDEX: "MetadataIndex",
    OP_SUMMARY_OFFSET: "SummaryOffset",
    OP_DATA_END: "DataEnd",
}
FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class _Bad(Exception):
    """A record that cannot be parsed; the message says what is wrong."""


def _opname(op: int) -> str:
    return OPCODE_NAMES.get(op, f"opcode 0x{op:02x}")


class _Cursor:
    """Bounds-checked little-endian reads from ``buf[pos:end]``."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf, pos: int, end: int):
        self.buf, self.pos, self.end = buf, pos, end

    def _take(self, n: int, what: str) -> int:
        p = self.pos
        if n < 0 or p + n > self.end:
            raise _Bad(f"{what} needs {n} bytes, {self.end - p} left in the record")
        self.pos = p + n
        return p

    def u8(self, what="uint8") -> int:
        return self.buf[self._take(1, what)]

    def u16(self, what="uint16") -> int:
        return _U16.unpack_from(self.buf, self._take(2, what))[0]

    def u32(self, what="uint32") -> int:
        return _U32.unpack_from(self.buf, self._take(4, what))[0]

    def u64(self, what="uint64") -> int:
        return _U64.unpack_from(self.buf, self._take(8, what))[0]

    def raw(self, n: int, what="bytes") -> bytes:
        p = self._take(n, what)
        return bytes(self.buf[p : p + n])

    def string(self, what="string") -> str:
        n = self.u32(what + " length")
        try:
            return self.raw(n, what).decode("utf-8")
        except UnicodeDecodeError as e:
            raise _Bad(f"{what} is not UTF-8: {e}") from None

    def bytes32(self, what="data") -> bytes:
        return self.raw(self.u32(what + " length"), what)

    def string_map(self, what="map") -> dict:
        n = self.u32(what + " length")
        sub = _Cursor(self.buf, self._take(n, what), self.pos)
        out = {}
        while sub.pos < sub.end:
            k = sub.string(what + " key")
            out[k] = sub.string(what + " value")
        return out


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


class Message(NamedTuple):
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: memoryview


@dataclass(frozen=True)
class ChunkIndex:
    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass(frozen=True)
class Statistics:
    message_count: int
    schema_count: int
    channel_count: int
    attachment_count: int
    metadata_count: int
    chunk_count: int
    message_start_time: int
    message_end_time: int
    channel_message_counts: dict


@dataclass
class Summary:
    start: int
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    chunk_indexes: list = field(default_factory=list)
    statistics: Statistics | None = None


@dataclass(frozen=True)
class ChunkInfo:
    """One chunk record of the data section: where it is, its time range, whether it read."""

    offset: int
    length: int  # of the whole record
    message_start_time: int
    message_end_time: int
    compression: str
    messages: int  # messages read from it
    ok: bool
    reason: str = ""


@dataclass
class McapScan:
    path: str
    size: int
    profile: str = ""
    library: str = ""
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)  # Message, in file order
    chunks: list = field(default_factory=list)  # ChunkInfo
    metadata: dict = field(default_factory=dict)  # Metadata records: name -> {key: value}
    summary: Summary | None = None
    damage: list = field(default_factory=list)
    data_end: int = 8  # just after the last intact data-section record
    data_end_record: bool = False  # a DataEnd record was read
    closed: bool = False  # DataEnd, footer and trailing magic intact
    lost_in_chunks: int = 0  # messages the MessageIndex of damaged chunks lists
    unknown_channel: int = 0  # messages on a channel id never defined (skipped)

    @property
    def expected_messages(self) -> int | None:
        """The message count of the intact summary's Statistics record, if there is one."""
        if self.summary is not None and self.summary.statistics is not None:
            return self.summary.statistics.message_count
        return None

    @property
    def damaged(self) -> bool:
        return bool(self.damage)


# -- records ----------------------------------------------------------------------------------


def _schema(c: _Cursor) -> Schema:
    sid = c.u16("schema id")
    name = c.string("schema name")
    enc = c.string("schema encoding")
    data = c.bytes32("schema data")
    return Schema(sid, name, enc, data)


def _channel(c: _Cursor) -> Channel:
    cid = c.u16("channel id")
    sid = c.u16("channel schema id")
    topic = c.string("channel topic")
    enc = c.string("channel message encoding")
    meta = c.string_map("channel metadata")
    return Channel(cid, sid, topic, enc, meta)


def _chunk_index(c: _Cursor) -> ChunkIndex:
    t0, t1, off, ln = c.u64(), c.u64(), c.u64(), c.u64()
    n = c.u32("message index offsets length")
    sub = _Cursor(c.buf, c._take(n, "message index offsets"), c.pos)
    offsets = {}
    while sub.pos < sub.end:
        cid = sub.u16()
        offsets[cid] = sub.u64()
    mil = c.u64()
    comp = c.string("compression")
    return ChunkIndex(t0, t1, off, ln, offsets, mil, comp, c.u64(), c.u64())


def _statistics(c: _Cursor) -> Statistics:
    vals = [c.u64(), c.u16(), c.u32(), c.u32(), c.u32(), c.u32(), c.u64(), c.u64()]
    n = c.u32("channel message counts length")
    sub = _Cursor(c.buf, c._take(n, "channel message counts"), c.pos)
    counts = {}
    while sub.pos < sub.end:
        cid = sub.u16()
        counts[cid] = sub.u64()
    return Statistics(*vals, counts)


# The largest chunk this reader inflates (bytes). rosbag2 and the mcap writers make chunks of
# 1-4 MiB; a chunk that declares more, or inflates beyond what it declares, is damage: a 49 KB
# zstd chunk that inflated to 1.5 GiB used 3.2 GB of memory in every verb before this bound.
MAX_CHUNK_BYTES = 64 << 20


def _decompress(comp: str, raw, usize: int) -> bytes:
    """The chunk's records, never more than its declared ``usize`` bytes (nor
    MAX_CHUNK_BYTES): decompression stops one byte past it and the chunk is bad."""
    if comp == "":
        return bytes(raw)
    if usize > MAX_CHUNK_BYTES:
        raise _Bad(
            f"the chunk declares {usize} bytes uncompressed, more than the {MAX_CHUNK_BYTES} this "
            "reader inflates"
        )
    try:
        if comp == "zstd":
            d = zstd.ZstdDecompressor()
            out = d.decompress(bytes(raw), max_length=usize + 1)
        elif comp == "lz4":
            import lz4.frame

            d = lz4.frame.LZ4FrameDecompressor()
            out = d.decompress(bytes(raw), max_length=usize + 1)
        else:
            raise _Bad(f"unknown chunk compression {comp!r}")
    except _Bad:
        raise
    except Exception as e:  # noqa: BLE001 - every codec has its own error types
        raise _Bad(f"{comp} decompression failed: {type(e).__name__}: {e}") from None
    if len(out) > usize:
        raise _Bad(f"decompresses beyond the {usize} bytes the chunk declares (stopped there)")
    return out


# -- the scan -------------------------------------------------------------------------------


def _read_summary(buf, name: str, scan: McapScan) -> tuple[int, Summary | None]:
    """(end of the data section, the summary or None). Damage in the tail is recorded."""
    n = len(buf)
    if n < 2 * len(MAGIC) + FOOTER_SIZE or bytes(buf[n - 8 :]) != MAGIC:
        return n, None  # not closed (or truncated): no footer to trust
    fp = n - 8 - FOOTER_SIZE
    op, ln = _REC.unpack_from(buf, fp)
    if op != OP_FOOTER or ln != 20:
        scan.damage.append(
            Damage(name, fp, "the file ends with the MCAP magic but no Footer record before it")
        )
        return n, None
    summary_start, _offset_start, crc = struct.unpack_from("<QQI", buf, fp + 9)
    scan.closed = True
    if summary_start == 0:
        return fp, None
    if not 8 <= summary_start <= fp:
        scan.damage.append(
            Damage(name, fp, f"the Footer's summary_start {summary_start} is outside the file")
        )
        scan.closed = False
        return fp, None
    if crc and zlib.crc32(buf[summary_start : fp + 9 + 16]) != crc:
        scan.damage.append(
            Damage(name, summary_start, "summary section CRC mismatch: the summary is not used")
        )
        return summary_start, None
    summary = Summary(start=summary_start)
    pos = summary_start
    try:
        while pos < fp:
            if pos + 9 > fp:
                raise _Bad("a record header runs into the Footer")
            op, ln = _REC.unpack_from(buf, pos)
            body, nxt = pos + 9, pos + 9 + ln
            if nxt > fp:
                raise _Bad(f"{_opname(op)} record of {ln} bytes runs into the Footer")
            c = _Cursor(buf, body, nxt)
            if op == OP_SCHEMA:
                s = _schema(c)
                summary.schemas[s.id] = s
            elif op == OP_CHANNEL:
                ch = _channel(c)
                summary.channels[ch.id] = ch
            elif op == OP_CHUNK_INDEX:
                summary.chunk_indexes.append(_chunk_index(c))
            elif op == OP_STATISTICS:
                summary.statistics = _statistics(c)
            pos = nxt
    except _Bad as e:
        scan.damage.append(Damage(name, pos, f"summary section: {e}; the summary is not used"))
        return summary_start, None
    return summary_start, summary


def _parse_chunk(buf, body: int, end: int, scan: McapScan, messages: list) -> tuple:
    """Reads one Chunk record's content into ``messages`` (and the scan's schemas/channels).
    Returns (start_time, end_time, compression). Raises _Bad: when the chunk has a CRC, nothing
    of it is kept; without one, the messages before the broken inner record are."""
    c = _Cursor(buf, body, end)
    t0, t1, usize, crc = c.u64(), c.u64(), c.u64(), c.u32()
    comp = c.string("compression")
    clen = c.u64("compressed size")
    if clen != end - c.pos:
        raise _Bad(f"compressed size {clen} does not match the {end - c.pos} bytes left")
    data = _decompress(comp, buf[c.pos : end], usize)
    if len(data) != usize:
        raise _Bad(f"decompressed to {len(data)} bytes, the chunk says {usize}")
    if crc and zlib.crc32(data) != crc:
        raise _Bad(f"CRC mismatch (stored 0x{crc:08x}, computed 0x{zlib.crc32(data):08x})")
    mv = memoryview(data)
    pos, n = 0, len(data)
    kept = len(messages)
    try:
        while pos < n:
            if pos + 9 > n:
                raise _Bad(f"record at chunk byte {pos}: header runs past the chunk")
            op, ln = _REC.unpack_from(data, pos)
            b, nxt = pos + 9, pos + 9 + ln
            if nxt > n:
                raise _Bad(
                    f"{_opname(op)} record at chunk byte {pos}: {ln} bytes run past the chunk "
                    f"({n} bytes)"
                )
            if op == OP_MESSAGE:
                if ln < _MSG.size:
                    raise _Bad(f"Message record at chunk byte {pos} is {ln} bytes long")
                cid, seq, lt, pt = _MSG.unpack_from(data, b)
                messages.append(Message(cid, seq, lt, pt, mv[b + _MSG.size : nxt]))
            elif op == OP_SCHEMA:
                s = _schema(_Cursor(data, b, nxt))
                scan.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                ch = _channel(_Cursor(data, b, nxt))
                scan.channels.setdefault(ch.id, ch)
            pos = nxt
    except _Bad:
        if crc:
            del messages[kept:]
        raise
    return t0, t1, comp


def _count_index_after(buf, pos: int, limit: int) -> tuple[int, int]:
    """(messages listed, end offset) of the MessageIndex records right after ``pos``."""
    count = 0
    while pos + 9 <= limit:
        op, ln = _REC.unpack_from(buf, pos)
        if op != OP_MESSAGE_INDEX or pos + 9 + ln > limit or ln < 6:
            break
        (n,) = _U32.unpack_from(buf, pos + 9 + 2)
        count += n // 16
        pos += 9 + ln
    return count, pos


def scan_mcap(path) -> McapScan:
    """Reads every intact record of an MCAP file (see the module doc). Raises BagNotFound for a
    missing file and BagFormatError for a file that is not MCAP at all (no magic at byte 0)."""
    p = Path(path)
    try:
        buf = p.read_bytes()
    except FileNotFoundError:
        raise BagNotFound(f"{p}: no such file") from None
    except IsADirectoryError:
        raise BagFormatError(f"{p}: is a directory, not an MCAP file") from None
    except OSError as e:
        raise BagFormatError(f"{p}: cannot read: {e.strerror or e}") from None
    name = str(p)
    if len(buf) < len(MAGIC) or buf[: len(MAGIC)] != MAGIC:
        raise BagFormatError(f"{p}: not an MCAP file (no MCAP magic at byte 0)")
    scan = McapScan(path=name, size=len(buf))
    data_end, scan.summary = _read_summary(buf, name, scan)
    resume = (
        sorted(ci.chunk_start_offset for ci in scan.summary.chunk_indexes)
        if (scan.summary)
        else []
    )
    pos = len(MAGIC)
    scan.data_end = pos
    messages = scan.messages
    first = True
    while pos < data_end:
        broken = None
        if pos + 9 > data_end:
            broken = (
                f"truncated: a record header needs 9 bytes, {data_end - pos} are left "
                f"(file size {len(buf)})"
            )
        else:
            op, ln = _REC.unpack_from(buf, pos)
            body, nxt = pos + 9, pos + 9 + ln
            if op == 0 or 0x10 <= op < 0x80:
                broken = f"unknown record opcode 0x{op:02x} (corrupted data)"
            elif nxt > data_end:
                broken = (
                    f"truncated: {_opname(op)} record of {ln} bytes runs past the end of the "
                    f"{'data section' if data_end < len(buf) else 'file'} ({data_end - body} "
                    "bytes left)"
                )
            elif first and op != OP_HEADER:
                broken = f"the first record is {_opname(op)}, not Header"
        if broken is not None:
            scan.damage.append(Damage(name, pos, broken))
            nxt_chunk = next((o for o in resume if o > pos), None)
            if nxt_chunk is None:
                break
            pos = nxt_chunk
            first = False
            continue
        first = False
        c = _Cursor(buf, body, nxt)
        try:
            if op == OP_HEADER:
                scan.profile = c.string("profile")
                scan.library = c.string("library")
            elif op == OP_SCHEMA:
                s = _schema(c)
                scan.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                ch = _channel(c)
                scan.channels.setdefault(ch.id, ch)
            elif op == OP_MESSAGE:
                if ln < _MSG.size:
                    raise _Bad(f"Message record is {ln} bytes long")
                cid, seq, lt, pt = _MSG.unpack_from(buf, body)
                messages.append(Message(cid, seq, lt, pt, memoryview(buf)[body + _MSG.size : nxt]))
            elif op == OP_CHUNK:
                before = len(messages)
                try:
                    t0, t1, comp = _parse_chunk(buf, body, nxt, scan, messages)
                    scan.chunks.append(
                        ChunkInfo(pos, nxt - pos, t0, t1, comp, len(messages) - before, True)
                    )
                except _Bad as e:
                    listed, _ = _count_index_after(buf, nxt, data_end)
                    got = len(messages) - before
                    lost = max(listed - got, 0)
                    scan.lost_in_chunks += lost
                    scan.chunks.append(ChunkInfo(pos, nxt - pos, 0, 0, "", got, False, str(e)))
                    scan.damage.append(
                        Damage(
                            name,
                            pos,
                            f"Chunk record: {e}"
                            + (f"; {lost} messages of its index lost" if listed else ""),
                        )
                    )
            elif op == OP_METADATA:
                key = c.string("metadata name")
                scan.metadata[key] = c.string_map("metadata")
            elif op == OP_DATA_END:
                scan.data_end_record = True
                scan.data_end = nxt
                break
            elif op == OP_FOOTER:
                break
        except _Bad as e:
            scan.damage.append(Damage(name, pos, f"{_opname(op)} record: {e}"))
        pos = nxt
        scan.data_end = pos
    if scan.summary is not None:
        for k, s in scan.summary.schemas.items():
            scan.schemas.setdefault(k, s)
        for k, ch in scan.summary.channels.items():
            scan.channels.setdefault(k, ch)
    if not scan.data_end_record:
        scan.closed = False
    known = scan.channels
    bad = sum(1 for m in messages if m.channel_id not in known)
    if bad:
        scan.unknown_channel = bad
        scan.messages = [m for m in messages if m.channel_id in known]
        scan.damage.append(
            Damage(
                name,
                scan.data_end,
                f"{bad} messages on channels whose Channel record was lost; they are skipped",
            )
        )
    return scan
