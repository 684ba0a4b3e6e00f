"""sensor_msgs/JointState in its CDR wire form, encoded and decoded with numpy.

rclpy converts a JointState field by field between Python lists and C structs; for the
23-name modal state that costs about 15 µs to build and serialise and 30 µs to deserialise,
more than the analysis of the sample itself. The simulator publishes thousands of samples
a second, so both ends handle the bytes directly: the same message, byte for byte, as
``rclpy.serialization.serialize_message`` gives (``test/test_joint_state_cdr.py``).

The layout (OMG CDR, little endian, as Fast DDS writes a ROS 2 message): a 4-byte
encapsulation header ``00 01 00 00``, then, aligned to the field size counted from the end
of that header, ``header.stamp.sec`` (int32), ``header.stamp.nanosec`` (uint32),
``header.frame_id`` (uint32 length with the NUL, bytes, NUL), ``name`` (uint32 count, then each
string as above), and ``position``, ``velocity``, ``effort`` (uint32 count, float64 values).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"      # CDR, little endian
_ORIGIN = len(ENCAPSULATION)             # alignment is counted from the end of the header
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _pad(offset: int, size: int) -> int:
    """Offset rounded up to a multiple of ``size`` from the alignment origin."""
    return offset + (-(offset - _ORIGIN)) % size


def _encode_string(out: bytearray, text: str) -> None:
    data = text.encode() + b"\x00"
    out.extend(b"\x00" * (_pad(len(out), 4) - len(out)))
    out.extend(_U32.pack(len(data)) + data)


@dataclass(frozen=True)
class JointStateArrays:
    """A decoded JointState: stamp [s] as (sec, nanosec), names, and float64 arrays (views on
    the message bytes, read-only)."""

    sec: int
    nanosec: int
    frame_id: str
    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class JointStateEncoder:
    """Messages with fixed ``names``, ``frame_id`` and array lengths, many at a time.

    ``encode(sec, nanosec, position, velocity, effort)`` takes (k,) stamps and (k, n) arrays
    (``effort`` may have 0 columns) and returns k messages as bytes, ready for
    ``Publisher.publish``."""

    def __init__(self, names: Sequence[str], n_position: int, n_velocity: int, n_effort: int,
                 frame_id: str = ""):
        head = bytearray(ENCAPSULATION + _STAMP.pack(0, 0))
        _encode_string(head, frame_id)
        head.extend(b"\x00" * (_pad(len(head), 4) - len(head)))
        head.extend(_U32.pack(len(names)))
        for name in names:
            _encode_string(head, name)
        self._offsets = []
        for count in (n_position, n_velocity, n_effort):
            head.extend(b"\x00" * (_pad(len(head), 4) - len(head)))
            head.extend(_U32.pack(count))
            if count:
                head.extend(b"\x00" * (_pad(len(head), 8) - len(head)))
            self._offsets.append((len(head), count))
            head.extend(b"\x00" * (8 * count))
        self.template = np.frombuffer(bytes(head), dtype=np.uint8)

    @property
    def size(self) -> int:
        """Bytes per message."""
        return self.template.size

    def encode(self, sec: np.ndarray, nanosec: np.ndarray, *arrays: np.ndarray) -> list[bytes]:
        k = len(sec)
        out = np.tile(self.template, (k, 1))
        out[:, 4:12].view("<i4")[:, 0] = sec
        out[:, 4:12].view("<u4")[:, 1] = nanosec
        for values, (offset, count) in zip(arrays, self._offsets):
            if count:
                out[:, offset:offset + 8 * count].view("<f8")[:] = np.asarray(values, dtype=float).reshape(k, count)
        return [row.tobytes() for row in out]


class JointStateDecoder:
    """Decodes JointState bytes; names equal to the previous message's (the usual case for a
    stream) are recognised by their bytes and not decoded again. Raises ValueError on a
    malformed message."""

    def __init__(self):
        self._names_bytes = b""
        self._names: tuple[str, ...] = ()

    def decode(self, data: bytes) -> JointStateArrays:
        try:
            return self._decode(memoryview(data))
        except (struct.error, UnicodeDecodeError, IndexError, ValueError) as err:
            raise ValueError(f"malformed JointState CDR ({len(data)} bytes): {err}") from None

    def _decode(self, buf: memoryview) -> JointStateArrays:
        if bytes(buf[:4]) != ENCAPSULATION:
            raise ValueError(f"not little-endian CDR (encapsulation {bytes(buf[:4]).hex()})")
        sec, nanosec = _STAMP.unpack_from(buf, 4)
        frame_id, offset = _read_string(buf, 12)
        names_start = _pad(offset, 4)
        cached = self._names_bytes
        if cached and buf[names_start:names_start + len(cached)] == cached:
            offset = names_start + len(cached)          # the same names as the last message
        else:
            offset = self._decode_names(buf, names_start)
        arrays = []
        for _ in range(3):
            values, offset = _read_doubles(buf, offset)
            arrays.append(values)
        return JointStateArrays(sec, nanosec, frame_id, self._names, *arrays)

    def _decode_names(self, buf: memoryview, start: int) -> int:
        (count,) = _U32.unpack_from(buf, start)
        offset = start + 4
        for _ in range(count):
            offset = _skip_string(buf, offset)
        self._names_bytes, self._names = bytes(buf[start:offset]), _strings(buf, start + 4, count)
        return offset


def _skip_string(buf: memoryview, offset: int) -> int:
    """The offset after the string at ``offset`` (aligned first)."""
    offset = _pad(offset, 4)
    (length,) = _U32.unpack_from(buf, offset)
    end = offset + 4 + length
    if length == 0 or end > len(buf) or buf[end - 1] != 0:
        raise ValueError(f"bad string at byte {offset}")
    return end


def _read_string(buf: memoryview, offset: int) -> tuple[str, int]:
    end = _skip_string(buf, offset)
    return bytes(buf[_pad(offset, 4) + 4:end - 1]).decode(), end


def _strings(buf: memoryview, offset: int, count: int) -> tuple[str, ...]:
    out = []
    for _ in range(count):
        text, offset = _read_string(buf, offset)
        out.append(text)
    return tuple(out)


def _read_doubles(buf: memoryview, offset: int) -> tuple[np.ndarray, int]:
    offset = _pad(offset, 4)
    (count,) = _U32.unpack_from(buf, offset)
    offset += 4
    if count:
        offset = _pad(offset, 8)
    end = offset + 8 * count
    if end > len(buf):
        raise ValueError(f"array of {count} doubles runs past the end ({len(buf)} bytes)")
    return np.frombuffer(buf, dtype="<f8", count=count, offset=offset), end
