"""Vectorised decoding of SPENCER ``TrackedPersons`` from raw ROS1 or CDR bytes.

A ``TrackedPerson`` has a fixed size (no strings or sequences), so the tracks of one message are
one ``numpy.frombuffer`` over a structured dtype instead of ~10 Python objects per track: the
import's dominant cost drops ~50x for 20 tracks. Used only for connections whose definition is exactly
SPENCER's (same md5 / RIHS01); any size inconsistency raises ValueError and the caller falls back
to rosbags' generic deserialiser.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TrackArrays", "spencer_tracks_cdr", "spencer_tracks_ros1"]

_FIELDS: list[tuple[Any, ...]] = [
    ("track_id", "<u8"), ("is_occluded", "u1"), ("is_matched", "u1"), ("detection_id", "<u8"),
    ("age_sec", "<i4"), ("age_nsec", "<u4"), ("position", "<f8", (3,)), ("orientation", "<f8", (4,)),
    ("pose_covariance", "<f8", (36,)), ("linear", "<f8", (3,)), ("angular", "<f8", (3,)),
    ("twist_covariance", "<f8", (36,)),
]  # fmt: skip

# ROS1: packed, 706 bytes per track.
_ROS1_TRACK = np.dtype(_FIELDS)


def _cdr_dtype() -> np.dtype:
    """CDR (XCDR1) layout: 8-byte fields 8-aligned; 712 bytes per track (a multiple of 8, no tail padding)."""
    names, formats, offsets = [], [], []
    offset = 0
    for field in _FIELDS:
        dt = np.dtype((field[1], field[2])) if len(field) == 3 else np.dtype(field[1])
        base = dt.base.itemsize
        offset = (offset + base - 1) // base * base
        names.append(field[0])
        formats.append(dt)
        offsets.append(offset)
        offset += dt.itemsize
    layout: Any = {"names": names, "formats": formats, "offsets": offsets, "itemsize": (offset + 7) // 8 * 8}
    cdr: np.dtype[Any] = np.dtype(layout)  # a dict layout; numpy's stubs type it as a TypedDict
    return cdr


_CDR_TRACK = _cdr_dtype()
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")


@dataclass(frozen=True)
class TrackArrays:
    """The tracks of one message.

    Attributes:
        stamp_ns: header stamp, ns.
        frame_id: header frame.
        ids: (P,) int64.
        positions: (P, 2) float64, m, header frame.
        velocities: (P, 2) float64, m/s, header frame.
        occluded: (P,) bool.
    """

    stamp_ns: int
    frame_id: str
    ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    occluded: NDArray[np.bool_]


def _arrays(stamp_ns: int, frame: str, tracks: np.ndarray) -> TrackArrays:
    return TrackArrays(
        stamp_ns,
        frame,
        (tracks["track_id"] & np.uint64(0x7FFFFFFFFFFFFFFF)).astype(np.int64),
        tracks["position"][:, :2].astype(np.float64),
        tracks["linear"][:, :2].astype(np.float64),
        tracks["is_occluded"] != 0,
    )


def spencer_tracks_ros1(raw: bytes | memoryview) -> TrackArrays:
    """Decode ROS1 bytes of ``spencer_tracking_msgs/TrackedPersons``.

    Raises:
        ValueError: the bytes are not exactly one such message.
    """
    buf = memoryview(raw)
    try:
        sec, nsec = _TIME.unpack_from(buf, 4)  # after the uint32 seq
        (length,) = _U32.unpack_from(buf, 12)
        frame = bytes(buf[16 : 16 + length]).decode()
        (count,) = _U32.unpack_from(buf, 16 + length)
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(str(exc)) from None
    start = 20 + length
    if start + count * _ROS1_TRACK.itemsize != len(buf):
        raise ValueError("TrackedPersons size mismatch")
    tracks = np.frombuffer(buf, _ROS1_TRACK, count, start)
    return _arrays(int(sec) * 1_000_000_000 + int(nsec), frame, tracks)


def spencer_tracks_cdr(raw: bytes | memoryview) -> TrackArrays:
    """Decode little-endian CDR bytes (with the 4-byte encapsulation header) of ``TrackedPersons``.

    Raises:
        ValueError: big-endian data, or the bytes are not exactly one such message.
    """
    buf = memoryview(raw)
    if len(buf) < 4 or bytes(buf[:2]) != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    body = buf[4:]
    try:
        sec, nsec = _TIME.unpack_from(body, 0)
        (length,) = _U32.unpack_from(body, 8)  # includes the terminating NUL
        frame = bytes(body[12 : 12 + max(length - 1, 0)]).decode()
        pos = 12 + length
        pos = (pos + 3) // 4 * 4
        (count,) = _U32.unpack_from(body, pos)
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(str(exc)) from None
    pos += 4
    if count:
        pos = (pos + 7) // 8 * 8
    end = pos + count * _CDR_TRACK.itemsize
    if not (end <= len(body) <= end + 3):  # CDR payloads are padded to a multiple of 4 bytes
        raise ValueError("TrackedPersons size mismatch")
    tracks = np.frombuffer(body, _CDR_TRACK, count, pos) if count else np.zeros(0, _CDR_TRACK)
    return _arrays(int(sec) * 1_000_000_000 + int(nsec), frame, tracks)
