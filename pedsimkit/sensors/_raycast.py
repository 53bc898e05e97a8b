"""Analytic 2-D ray casting against segments and discs, batched over sensors (numba).

The kernel works "primitive-major", like a z-buffer: for every sensor it walks over the primitives
of its environment once, works out which beams the primitive can possibly intersect from its
angular extent as seen from the sensor, and intersects only those beams. A room wall then costs
the beams it covers, a leg a handful of beams, and a primitive farther away than the maximum range
nothing. Intersections are exact (ray-segment cross products, ray-circle quadratic); the angular
interval is only a conservative filter, widened by ``_ANGLE_TOLERANCE``.

Everything is computed in each sensor's *beam-0 frame*: origin at the sensor, +x along beam 0,
beam ``i`` at angle ``i * increment`` counter-clockwise.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["beam_points", "cast_rays"]

_TWO_PI = 2.0 * math.pi
_ANGLE_TOLERANCE = 1e-7
"""rad; widens each primitive's beam interval so rounding never drops a beam that touches it."""
_PARALLEL_EPSILON = 1e-12
"""|u x e| below this: the beam runs parallel to the segment and cannot hit it."""


@numba.njit(cache=True)
def _wrap_positive(angle: float) -> float:
    """Angle in [0, 2 pi)."""
    a = angle % _TWO_PI
    return a + _TWO_PI if a < 0.0 else a


@numba.njit(cache=True)
def _beam_span(a_lo: float, a_hi: float, shift: float, increment: float, n_beams: int) -> tuple[int, int]:
    """Beams ``[first, last]`` whose angle lies in ``[a_lo, a_hi] + shift`` (none when first > last)."""
    first = math.ceil((a_lo + shift - _ANGLE_TOLERANCE) / increment)
    last = math.floor((a_hi + shift + _ANGLE_TOLERANCE) / increment)
    first = max(first, 0)
    last = min(last, n_beams - 1)
    return first, last


@numba.njit(cache=True)
def _segment_into(
    px: float,
    py: float,
    qx: float,
    qy: float,
    dirs: NDArray[np.float64],
    increment: float,
    out: NDArray[np.float64],
) -> None:
    """Lower ``out`` (B,) where beams hit segment p-q (beam-0 frame, sensor at the origin)."""
    n_beams = dirs.shape[0]
    cross_pq = px * qy - py * qx
    dot_pq = px * qx + py * qy
    if abs(cross_pq) < _PARALLEL_EPSILON and dot_pq <= 0.0:
        return  # the sensor lies on the segment: degenerate, no defined first hit
    if cross_pq < 0.0:  # order the end points counter-clockwise as seen from the sensor
        px, py, qx, qy = qx, qy, px, py
    a_lo = _wrap_positive(math.atan2(py, px))
    a_hi = a_lo + math.atan2(abs(cross_pq), dot_pq)  # the subtended angle, in [0, pi]
    ex, ey = qx - px, qy - py
    t_numerator = px * ey - py * ex  # cross(p, e), shared by all beams
    for shift in (-_TWO_PI, 0.0):  # an interval past 2 pi wraps onto the first beams
        first, last = _beam_span(a_lo, a_hi, shift, increment, n_beams)
        for i in range(first, last + 1):
            ux, uy = dirs[i, 0], dirs[i, 1]
            denom = ux * ey - uy * ex
            if abs(denom) < _PARALLEL_EPSILON:
                continue
            t = t_numerator / denom
            s = (px * uy - py * ux) / denom
            if t >= 0.0 and 0.0 <= s <= 1.0 and t < out[i]:
                out[i] = t


@numba.njit(cache=True)
def _circle_into(
    cx: float, cy: float, radius: float, dirs: NDArray[np.float64], increment: float, out: NDArray[np.float64]
) -> None:
    """Lower ``out`` (B,) where beams hit the disc at (cx, cy) (beam-0 frame, sensor at the origin)."""
    n_beams = dirs.shape[0]
    dist_sq = cx * cx + cy * cy
    radius_sq = radius * radius
    if dist_sq <= radius_sq:  # the sensor is inside the disc: every beam is blocked at once
        for i in range(n_beams):
            out[i] = 0.0
        return
    dist = math.sqrt(dist_sq)
    a_centre = _wrap_positive(math.atan2(cy, cx))
    half = math.asin(radius / dist)
    c_term = dist_sq - radius_sq
    for shift in (-_TWO_PI, 0.0, _TWO_PI):  # the interval may reach below 0 or past 2 pi
        first, last = _beam_span(a_centre - half, a_centre + half, shift, increment, n_beams)
        for i in range(first, last + 1):
            b = cx * dirs[i, 0] + cy * dirs[i, 1]
            disc = b * b - c_term
            if disc < 0.0 or b <= 0.0:
                continue
            t = b - math.sqrt(disc)
            if t < out[i]:
                out[i] = t


@numba.njit(cache=True)
def _cast_one(
    k: int,
    ox: float,
    oy: float,
    angle0: float,
    env: int,
    seg: NDArray[np.float64],
    seg_valid: NDArray[np.bool_],
    circ: NDArray[np.float64],
    circ_valid: NDArray[np.bool_],
    circ_owner: NDArray[np.int64],
    dirs: NDArray[np.float64],
    increment: float,
    max_range: float,
    out: NDArray[np.float64],
) -> None:
    c0, s0 = math.cos(angle0), math.sin(angle0)
    for j in range(seg.shape[1]):
        if not seg_valid[env, j]:
            continue
        # Into the beam-0 frame: translate to the sensor, rotate by -angle0.
        ax, ay = seg[env, j, 0] - ox, seg[env, j, 1] - oy
        bx, by = seg[env, j, 2] - ox, seg[env, j, 3] - oy
        # Keep only the part of the segment within the maximum range (a hit beyond reads max range
        # anyway): |a + s e| = max_range at s0, s1. Nothing left: the segment is out of reach.
        ex, ey = bx - ax, by - ay
        len_sq = ex * ex + ey * ey
        if len_sq <= 0.0:
            continue
        half_b = ax * ex + ay * ey
        disc = half_b * half_b - len_sq * (ax * ax + ay * ay - max_range * max_range)
        if disc <= 0.0:
            continue
        root = math.sqrt(disc)
        s_lo = max(0.0, (-half_b - root) / len_sq)
        s_hi = min(1.0, (-half_b + root) / len_sq)
        if s_lo >= s_hi:
            continue
        ax, ay, bx, by = ax + s_lo * ex, ay + s_lo * ey, ax + s_hi * ex, ay + s_hi * ey
        _segment_into(
            c0 * ax + s0 * ay, -s0 * ax + c0 * ay, c0 * bx + s0 * by, -s0 * bx + c0 * by, dirs, increment, out
        )
    for j in range(circ.shape[1]):
        if not circ_valid[env, j] or circ_owner[env, j] == k:
            continue
        dx, dy = circ[env, j, 0] - ox, circ[env, j, 1] - oy
        radius = circ[env, j, 2]
        reach = max_range + radius
        if dx * dx + dy * dy > reach * reach:
            continue
        _circle_into(c0 * dx + s0 * dy, -s0 * dx + c0 * dy, radius, dirs, increment, out)


@numba.njit(cache=True)
def cast_rays(
    origins: NDArray[np.float64],
    angle0: NDArray[np.float64],
    env_of: NDArray[np.int64],
    active: NDArray[np.bool_],
    seg: NDArray[np.float64],
    seg_valid: NDArray[np.bool_],
    circ: NDArray[np.float64],
    circ_valid: NDArray[np.bool_],
    circ_owner: NDArray[np.int64],
    dirs: NDArray[np.float64],
    increment: float,
    max_range: float,
    ranges: NDArray[np.float64],
) -> None:
    """Distance to the first hit of every beam of every sensor, written into ``ranges``.

    Args:
        origins: (K, 2) float64, m, world frame; sensor positions.
        angle0: (K,) float64, rad, world frame; direction of beam 0 of each sensor.
        env_of: (K,) int64; the environment whose primitives each sensor sees.
        active: (K,) bool; inactive sensors read ``max_range`` on every beam.
        seg: (E, S, 4) float64, m, world frame; segments (x0, y0, x1, y1).
        seg_valid: (E, S) bool.
        circ: (E, C, 3) float64, m, world frame; discs (x, y, radius).
        circ_valid: (E, C) bool.
        circ_owner: (E, C) int64; sensor index k that does not see the disc (its own body), -1: none.
        dirs: (B, 2) float64; unit direction of beam i in the beam-0 frame, (cos, sin)(i * increment).
        increment: rad between neighbouring beams (> 0).
        max_range: m; beams with no hit nearer than this read it.
        ranges: (K, B) float64, m, output (a buffer the caller reuses, so that no fresh pages are
            faulted in every step): range of the first hit, ``max_range`` for no return, 0 when the
            sensor sits inside a disc.
    """
    for k in range(origins.shape[0]):
        ranges[k, :] = max_range
        if active[k]:
            _cast_one(
                k,
                origins[k, 0],
                origins[k, 1],
                angle0[k],
                env_of[k],
                seg,
                seg_valid,
                circ,
                circ_valid,
                circ_owner,
                dirs,
                increment,
                max_range,
                ranges[k],
            )


@numba.njit(cache=True)
def beam_points(
    ranges: NDArray[np.float64],
    directions: NDArray[np.float64],
    offset: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """End points ``offset + range * direction`` of every beam (numpy is slow on trailing axes of 2).

    Args:
        ranges: (K, B) float64, m.
        directions: (B, 2) float64; unit beam directions in the target frame.
        offset: (2,) float64, m; the sensor origin in the target frame.
        out: (K, B, 2) float64, m, written in place.
    """
    for k in range(ranges.shape[0]):
        for i in range(ranges.shape[1]):
            out[k, i, 0] = offset[0] + ranges[k, i] * directions[i, 0]
            out[k, i, 1] = offset[1] + ranges[k, i] * directions[i, 1]
