"""Trajectory files of a simulation (``pedsimkit simulate --out``): CSV at scale, NPZ and Parquet (columnar).

All three hold the same table, one row per agent per step: ``step,time,id,kind,x,y,vx,vy``
(m and m/s, world frame; ids are pedestrians 0..N-1, then robots). The CSV text is exactly
Python's ``f"{v:.6f}"`` for every number, written by a numba kernel in chunks of steps, so 10,000
agents x 300 steps take seconds instead of a minute.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numba
import numpy as np
from numpy.typing import NDArray

from pedsimkit._atomic import atomic_write
from pedsimkit.errors import ConfigError

__all__ = ["CSV_HEADER", "FORMATS", "trajectory_columns", "write_trajectories"]

CSV_HEADER = "step,time,id,kind,x,y,vx,vy"
FORMATS = (".csv", ".npz", ".parquet")
_SPLIT = 134217729.0  # 2^27 + 1: Veltkamp's splitter for an exact product of doubles
_FIXED_LIMIT = 1e9  # beyond this (or non-finite) the kernel defers to Python's formatting


@numba.njit(cache=True)
def _two_product(a: float, b: float) -> tuple[float, float]:
    """p + e == a * b exactly (Dekker), for products far from overflow."""
    p = a * b
    ca = _SPLIT * a
    a_hi = ca - (ca - a)
    a_lo = a - a_hi
    cb = _SPLIT * b
    b_hi = cb - (cb - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return p, e


@numba.njit(cache=True)
def _write_int(buf: NDArray[np.uint8], pos: int, value: int | np.integer[Any]) -> int:
    if value == 0:
        buf[pos] = 48
        return pos + 1
    digits = 0
    v = value
    while v > 0:
        v //= 10
        digits += 1
    for k in range(digits - 1, -1, -1):
        buf[pos + k] = 48 + value % 10
        value //= 10
    return pos + digits


@numba.njit(cache=True)
def _write_fixed6(buf: NDArray[np.uint8], pos: int, x: float) -> int:
    """``f"{x:.6f}"``: the exact binary value rounded half to even at 1e-6, sign kept for -0."""
    negative = x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0.0)
    a = abs(x)
    p, e = _two_product(a, 1e6)
    r = float(math.floor(p + 0.5))  # nearest to p, ties up; p - r is exact and in [-0.5, 0.5)
    # p half-way: the product's error e decides, or it is a true tie (to even).
    if p - r == -0.5 and (e < 0.0 or (e == 0.0 and r % 2.0 != 0.0)):
        r -= 1.0
    units = np.int64(r)
    if negative:
        buf[pos] = 45
        pos += 1
    pos = _write_int(buf, pos, units // 1000000)
    buf[pos] = 46
    frac = units % 1000000
    for k in range(6, 0, -1):
        buf[pos + k] = 48 + frac % 10
        frac //= 10
    return pos + 7


@numba.njit(cache=True)
def _format_steps(
    rows: NDArray[np.float64],
    first_step: int,
    times: NDArray[np.uint8],
    time_start: NDArray[np.int64],
    num_pedestrians: int,
    buf: NDArray[np.uint8],
) -> int:
    """CSV lines of rows (S, A, 4) for steps first_step.. into buf; returns the bytes written."""
    pedestrian = np.array([112, 101, 100, 101, 115, 116, 114, 105, 97, 110], np.uint8)  # "pedestrian"
    robot = np.array([114, 111, 98, 111, 116], np.uint8)  # "robot"
    pos = 0
    for s in range(rows.shape[0]):
        t = first_step + s
        for a in range(rows.shape[1]):
            pos = _write_int(buf, pos, t)
            buf[pos] = 44
            pos += 1
            for k in range(time_start[s], time_start[s + 1]):
                buf[pos] = times[k]
                pos += 1
            buf[pos] = 44
            pos = _write_int(buf, pos + 1, a)
            buf[pos] = 44
            pos += 1
            word = pedestrian if a < num_pedestrians else robot
            for k in range(word.shape[0]):
                buf[pos + k] = word[k]
            pos += word.shape[0]
            for c in range(4):
                buf[pos] = 44
                pos = _write_fixed6(buf, pos + 1, rows[s, a, c])
            buf[pos] = 10
            pos += 1
    return pos


def _write_csv(handle: BinaryIO, rows: NDArray[np.float64], dt: float, num_pedestrians: int) -> None:
    steps, agents, _ = rows.shape
    handle.write((CSV_HEADER + "\n").encode())
    if not (np.all(np.isfinite(rows)) and np.all(np.abs(rows) < _FIXED_LIMIT)):
        handle.write(_python_csv_body(rows, dt, num_pedestrians).encode())  # never on a sane run
        return
    chunk = max(1, 200_000 // max(agents, 1))  # about 200k lines (~20 MB) a write
    per_line = 2 * 20 + 16 + 10 + 4 * 20 + 8
    buffer = np.empty(chunk * max(agents, 1) * per_line, np.uint8)
    for start in range(0, steps, chunk):
        stop = min(steps, start + chunk)
        texts = [f"{t * dt:.6g}".encode() for t in range(start, stop)]
        time_start = np.cumsum([0] + [len(x) for x in texts]).astype(np.int64)
        times = np.frombuffer(b"".join(texts), np.uint8)
        used = _format_steps(rows[start:stop], start, times, time_start, num_pedestrians, buffer)
        handle.write(buffer[:used].tobytes())


def _python_csv_body(rows: NDArray[np.float64], dt: float, num_pedestrians: int) -> str:
    """The reference formatting, line by line (used for non-finite or huge values, and by tests)."""
    steps, agents, _ = rows.shape
    lines = []
    for t in range(steps):
        time = f"{t * dt:.6g}"
        for a in range(agents):
            x, y, vx, vy = rows[t, a]
            kind = "pedestrian" if a < num_pedestrians else "robot"
            lines.append(f"{t},{time},{a},{kind},{x:.6f},{y:.6f},{vx:.6f},{vy:.6f}\n")
    return "".join(lines)


def trajectory_columns(rows: NDArray[np.float64], dt: float, num_pedestrians: int) -> dict[str, NDArray[np.generic]]:
    """The table as columns of length T * A: step, id (int64), time, x, y, vx, vy (float64), kind (str)."""
    steps, agents, _ = rows.shape
    step = np.repeat(np.arange(steps, dtype=np.int64), agents)
    kind = np.where(np.arange(agents) < num_pedestrians, "pedestrian", "robot")
    flat = rows.reshape(steps * agents, 4)
    return {
        "step": step,
        "time": step * dt,
        "id": np.tile(np.arange(agents, dtype=np.int64), steps),
        "kind": np.tile(kind, steps),
        "x": flat[:, 0].copy(),
        "y": flat[:, 1].copy(),
        "vx": flat[:, 2].copy(),
        "vy": flat[:, 3].copy(),
    }


def write_trajectories(path: Path, rows: NDArray[np.float64], dt: float, num_pedestrians: int) -> None:
    """Write ``rows`` (T, A, 4) of x, y, vx, vy per step and agent atomically; the format by suffix.

    ``.csv``: the documented text; ``.npz``: the columns of :func:`trajectory_columns`;
    ``.parquet``: the same columns through pyarrow.
    """
    suffix = Path(path).suffix.lower()
    writer: Callable[[Path], object]
    if suffix == ".npz":
        writer = lambda tmp: _save_npz(tmp, trajectory_columns(rows, dt, num_pedestrians))  # noqa: E731
    elif suffix == ".parquet":
        try:  # pyarrow is imported only for .parquet (a large import)
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # pragma: no cover - pyarrow comes with rerun-sdk
            raise ConfigError(f"{path}: writing .parquet needs pyarrow (pip install pyarrow)") from None
        table = pa.table(trajectory_columns(rows, dt, num_pedestrians))
        writer = lambda tmp: pq.write_table(table, tmp)  # noqa: E731
    else:

        def writer(tmp: Path) -> None:
            with tmp.open("wb") as handle:
                _write_csv(handle, rows, dt, num_pedestrians)

    atomic_write(path, writer)


def _save_npz(path: Path, columns: dict[str, NDArray[np.generic]]) -> None:
    with path.open("wb") as handle:  # a handle: np.savez would append .npz to a temporary name
        np.savez(handle, **columns)  # type: ignore[arg-type]  # numpy's stub types **kwds as the allow_pickle bool
