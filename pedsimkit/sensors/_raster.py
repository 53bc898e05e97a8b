"""numba kernels behind :mod:`pedsimkit.sensors.maps` (one call rasterises every map of a batch).

Positions enter as robot-frame metres and are mapped to fractional cell coordinates by the
geometry's affine map ``(row_f, col_f) = A[:, :2] @ (x, y) + A[:, 2]``; a point lies in cell
``(floor(row_f), floor(col_f))`` and cell ``(i, j)`` has its centre at ``(i + 0.5, j + 0.5)``. The
affine map is a rotation or reflection scaled by ``1 / resolution``, so distances in cell units are
metres divided by the resolution.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["mark_footprints", "mark_points", "paint_discs"]


@numba.njit(cache=True)
def _to_cell(affine: NDArray[np.float64], x: float, y: float) -> tuple[float, float]:
    return (
        affine[0, 0] * x + affine[0, 1] * y + affine[0, 2],
        affine[1, 0] * x + affine[1, 1] * y + affine[1, 2],
    )


@numba.njit(cache=True)
def _mark_cells(
    points: NDArray[np.float64],
    valid: NDArray[np.bool_],
    affine: NDArray[np.float64],
    out: NDArray[np.float32],
) -> None:
    """The no-dilation case of :func:`mark_points`, written without unpredictable branches (3x faster)."""
    size_r, size_c = out.shape[2], out.shape[3]
    a00, a01, a02 = affine[0, 0], affine[0, 1], affine[0, 2]
    a10, a11, a12 = affine[1, 0], affine[1, 1], affine[1, 2]
    for k in range(points.shape[0]):
        for p in range(points.shape[1]):
            x, y = points[k, p, 0], points[k, p, 1]
            rf = a00 * x + a01 * y + a02
            cf = a10 * x + a11 * y + a12
            # NaN fails every comparison, so non-finite points drop out here too; int() is floor on [0, size).
            if valid[k, p] and 0.0 <= rf < size_r and 0.0 <= cf < size_c:
                out[k, 0, int(rf), int(cf)] = 1.0


@numba.njit(cache=True)
def mark_points(
    points: NDArray[np.float64],
    valid: NDArray[np.bool_],
    affine: NDArray[np.float64],
    offsets: NDArray[np.int64],
    out: NDArray[np.float32],
) -> None:
    """Set ``out[k, 0, row, col] = 1`` for the cell of every valid point, dilated by ``offsets``.

    Args:
        points: (K, P, 2) float64, m, robot frame.
        valid: (K, P) bool; non-finite points are skipped even when valid.
        affine: (2, 3) float64; metres to fractional cells.
        offsets: (M, 2) int64; (d_row, d_col) cells marked around each hit, (0, 0) included.
        out: (K, C, H, W) float32, written in place (channel 0).
    """
    if offsets.shape[0] == 1 and offsets[0, 0] == 0 and offsets[0, 1] == 0:
        _mark_cells(points, valid, affine, out)
        return
    size_r, size_c = out.shape[2], out.shape[3]
    for k in range(points.shape[0]):
        for p in range(points.shape[1]):
            if not valid[k, p]:
                continue
            rf, cf = _to_cell(affine, points[k, p, 0], points[k, p, 1])
            if not (-1e9 < rf < 1e9 and -1e9 < cf < 1e9):
                continue  # non-finite or absurdly far
            row, col = math.floor(rf), math.floor(cf)
            for m in range(offsets.shape[0]):
                rr, cc = row + offsets[m, 0], col + offsets[m, 1]
                if 0 <= rr < size_r and 0 <= cc < size_c:
                    out[k, 0, rr, cc] = 1.0


@numba.njit(cache=True)
def mark_footprints(radius_cells: NDArray[np.float64], affine: NDArray[np.float64], out: NDArray[np.float32]) -> None:
    """Mark each robot's disc at the robot-frame origin in channel 0.

    A cell is marked when its centre lies within the radius; the cell holding the origin always is.

    Args:
        radius_cells: (K,) float64, footprint radius in cells; negative: no footprint for that map.
        affine: (2, 3) float64; metres to fractional cells.
        out: (K, C, H, W) float32, written in place.
    """
    size_r, size_c = out.shape[2], out.shape[3]
    rf, cf = affine[0, 2], affine[1, 2]  # the origin (0, 0) in cell coordinates
    row0, col0 = math.floor(rf), math.floor(cf)
    for k in range(out.shape[0]):
        rad = radius_cells[k]
        if rad < 0.0:
            continue
        if 0 <= row0 < size_r and 0 <= col0 < size_c:
            out[k, 0, row0, col0] = 1.0
        for i in range(max(0, math.floor(rf - rad)), min(size_r, math.floor(rf + rad) + 1)):
            di = i + 0.5 - rf
            for j in range(max(0, math.floor(cf - rad)), min(size_c, math.floor(cf + rad) + 1)):
                dj = j + 0.5 - cf
                if di * di + dj * dj <= rad * rad:
                    out[k, 0, i, j] = 1.0


@numba.njit(cache=True)
def paint_discs(
    positions: NDArray[np.float64],
    values: NDArray[np.float64],
    valid: NDArray[np.bool_],
    radius_cells: NDArray[np.float64],
    affine: NDArray[np.float64],
    out: NDArray[np.float32],
) -> None:
    """Paint discs: channel 0 = 1 where covered, channels 1.. = the values of the nearest covering disc.

    A cell is covered by a disc when its centre lies within the radius, and the cell holding the
    disc centre always is (so a disc smaller than a cell never vanishes). Where discs overlap, the
    disc whose centre is nearest the cell centre wins (ties: the lower index).

    Args:
        positions: (K, P, 2) float64, m, robot frame; disc centres.
        values: (K, P, C - 1) float64; what channels 1.. hold for each disc.
        valid: (K, P) bool; non-finite positions are skipped even when valid.
        radius_cells: (K, P) float64, disc radius in cells.
        affine: (2, 3) float64; metres to fractional cells.
        out: (K, C, H, W) float32, zero on entry, written in place.
    """
    size_r, size_c = out.shape[2], out.shape[3]
    n_values = values.shape[2]
    best = np.empty((size_r, size_c))
    for k in range(positions.shape[0]):
        best[:, :] = np.inf
        for p in range(positions.shape[1]):
            if not valid[k, p]:
                continue
            x, y = positions[k, p, 0], positions[k, p, 1]
            rad = radius_cells[k, p]
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(rad)):
                continue
            rf, cf = _to_cell(affine, x, y)
            if not (-rad - 1.0 < rf < size_r + rad + 1.0 and -rad - 1.0 < cf < size_c + rad + 1.0):
                continue  # entirely off the map
            row_c, col_c = math.floor(rf), math.floor(cf)
            for i in range(max(0, math.floor(rf - rad)), min(size_r, math.floor(rf + rad) + 1)):
                di = i + 0.5 - rf
                for j in range(max(0, math.floor(cf - rad)), min(size_c, math.floor(cf + rad) + 1)):
                    dj = j + 0.5 - cf
                    d_sq = di * di + dj * dj
                    if (d_sq <= rad * rad or (i == row_c and j == col_c)) and d_sq < best[i, j]:
                        best[i, j] = d_sq
                        out[k, 0, i, j] = 1.0
                        for c in range(n_values):
                            out[k, 1 + c, i, j] = values[k, p, c]
