"""Dynamixel Protocol 2.0 on the wire: the packet layout, CRC-16, byte stuffing and the
instruction and error codes (ROBOTIS e-Manual, Protocol 2.0). Pure Python, shared by the servo
emulator (``dynamixel_emulator``) and its tests; the real driver uses dynamixel-sdk."""

from __future__ import annotations

import math

# --- protocol constants ------------------------------------------------------------------------

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
MAX_PACKET = 1024  # the SDK's TX/RXPACKET_MAX_LEN

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_FACTORY_RESET = 0x06
INST_REBOOT = 0x08
INST_CLEAR = 0x10
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92
INST_BULK_WRITE = 0x93

ERR_NONE = 0
ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
ERR_ALERT = 0x80

TICKS_PER_REV = 4096
RPM_UNIT = 0.229  # Profile/Present Velocity unit, rev/min
RAD_S_PER_VEL_UNIT = RPM_UNIT * 2.0 * math.pi / 60.0  # 0.02398 rad/s
REV_MIN2_UNIT = 214.577  # Profile Acceleration unit, rev/min^2
RAD_S2_PER_ACC_UNIT = REV_MIN2_UNIT * 2.0 * math.pi / 3600.0  # 0.3745 rad/s^2


# --- CRC and byte stuffing ---------------------------------------------------------------------


def _make_crc_table() -> list[int]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return table


_CRC_TABLE = _make_crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """The ROBOTIS CRC-16 (CRC-16/BUYPASS: poly 0x8005, init 0, no reflection, no final xor)."""
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte stuffing of the instruction+parameter bytes: each FF FF FD gets an extra FD."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-2] == 0xFF and out[-3] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Inverse of :func:`stuff` (FF FF FD FD -> FF FF FD)."""
    out = bytearray()
    i, n = 0, len(body)
    while i < n:
        out.append(body[i])
        if (
            body[i] == 0xFD
            and len(out) >= 3
            and out[-2] == 0xFF
            and out[-3] == 0xFF
            and i + 1 < n
            and body[i + 1] == 0xFD
        ):
            i += 2
        else:
            i += 1
    return bytes(out)


def _packet(dxl_id: int, body: bytes) -> bytes:
    body = stuff(body)
    head = HEADER + bytes([dxl_id & 0xFF, (len(body) + 2) & 0xFF, (len(body) + 2) >> 8]) + body
    c = crc16(head)
    return head + bytes([c & 0xFF, c >> 8])


def encode_instruction(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    return _packet(dxl_id, bytes([instruction]) + bytes(params))


def encode_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return _packet(dxl_id, bytes([INST_STATUS, error & 0xFF]) + bytes(params))


class PacketError(ValueError):
    """A byte string that is not one well-formed Protocol 2.0 packet."""


def decode_packet(data: bytes) -> tuple[int, int, bytes]:
    """One complete packet -> (id, instruction, unstuffed parameters). For a status packet the
    instruction is 0x55 and the parameters start with the error byte. Raises PacketError."""
    data = bytes(data)
    if len(data) < 10 or data[:4] != HEADER:
        raise PacketError(f"not a Protocol 2.0 packet: {data[:12].hex(' ')}")
    length = data[5] | (data[6] << 8)
    if len(data) != 7 + length or length < 3:
        raise PacketError(f"length field {length} does not match {len(data)} bytes")
    crc = data[-2] | (data[-1] << 8)
    if crc16(data[:-2]) != crc:
        raise PacketError(f"CRC {crc:04X} != computed {crc16(data[:-2]):04X}")
    body = unstuff(data[7:-2])
    return data[4], body[0], body[1:]
