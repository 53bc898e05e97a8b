"""A time-indexed transform tree built from recorded ``/tf``, ``/tf_static`` and odometry, without ROS.

A transform ``parent -> child`` is the pose of ``child`` in ``parent``: a point ``p_c`` in the child
frame is ``p_p = R(q) p_c + t`` in the parent frame. Dynamic edges are interpolated at the asked
times (linear translation, spherical-linear rotation), static edges hold for all times, and a
lookup composes the edges of the one path between two frames of the tree (up or down each edge).
Frame ids are compared without a leading ``/`` (ROS1 tf accepted both).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedsimkit.errors import DataError

__all__ = [
    "TransformBuffer",
    "quat_multiply",
    "quat_rotate",
    "strip_frame",
    "yaw_of",
    "yaw_quaternion",
]

FloatArray = NDArray[np.float64]


def strip_frame(frame_id: str) -> str:
    """``"/odom"`` -> ``"odom"``: tf2 ignores one leading slash; so does pedsimkit."""
    return frame_id[1:] if frame_id.startswith("/") else frame_id


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of (..., 4) quaternions in ROS order (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conjugate(q: FloatArray) -> FloatArray:
    """Inverse of (..., 4) unit quaternions (x, y, z, w)."""
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate (..., 3) vectors by (..., 4) unit quaternions (x, y, z, w); broadcasts."""
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def yaw_of(q: FloatArray) -> FloatArray:
    """(...) rad: rotation about z of (..., 4) quaternions (x, y, z, w), in (-pi, pi]."""
    x, y, z, w = np.moveaxis(q, -1, 0)
    yaw: FloatArray = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return yaw


def yaw_quaternion(yaw: FloatArray) -> FloatArray:
    """(..., 4) quaternions (x, y, z, w) of a rotation by ``yaw`` (...) rad about z."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zero = np.zeros_like(half)
    return np.stack([zero, zero, np.sin(half), np.cos(half)], axis=-1)


def _normalise(q: FloatArray) -> FloatArray:
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, q / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 0.0, 1.0]))


def _slerp(q0: FloatArray, q1: FloatArray, w: FloatArray) -> FloatArray:
    """Spherical-linear interpolation of (K, 4) unit quaternions with weights (K,) in [0, 1]."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where((dot < 0.0)[:, None], -q1, q1)  # the short way round
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6  # nearly equal rotations: linear interpolation is exact enough
    safe = np.where(near, 1.0, sin_theta)
    a = np.where(near, 1.0 - w, np.sin((1.0 - w) * theta) / safe)
    b = np.where(near, w, np.sin(w * theta) / safe)
    return _normalise(a[:, None] * q0 + b[:, None] * q1)


@dataclass
class _Edge:
    """One parent -> child transform over time; ``stamps`` sorted, unique (ns)."""

    stamps: NDArray[np.int64]
    translation: FloatArray  # (M, 3) m
    rotation: FloatArray  # (M, 4) x, y, z, w
    static: bool

    def at(self, times: NDArray[np.int64], tolerance_ns: int) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """(K, 3) translation, (K, 4) rotation, (K,) bool: whether each time is covered."""
        k = len(times)
        if self.static:
            return (
                np.repeat(self.translation[-1:], k, 0),
                np.repeat(self.rotation[-1:], k, 0),
                np.ones(k, bool),
            )
        s = self.stamps
        ok = (times >= s[0] - tolerance_ns) & (times <= s[-1] + tolerance_ns)
        if len(s) == 1:
            return np.repeat(self.translation, k, 0), np.repeat(self.rotation, k, 0), ok
        hi = np.clip(np.searchsorted(s, times, side="right"), 1, len(s) - 1)
        lo = hi - 1
        span = (s[hi] - s[lo]).astype(np.float64)
        w = np.clip((times - s[lo]).astype(np.float64) / span, 0.0, 1.0)  # clamped: no extrapolation
        t = self.translation[lo] + w[:, None] * (self.translation[hi] - self.translation[lo])
        return t, _slerp(self.rotation[lo], self.rotation[hi], w), ok


class TransformBuffer:
    """Every recorded transform, queried as the pose of one frame in another at many times.

    Args:
        tolerance_s: how far, s, a lookup may lie outside a dynamic edge's time range (it is then
            clamped to the first/last sample); farther is "not covered".
    """

    def __init__(self, tolerance_s: float = 0.1) -> None:
        self.tolerance_ns = round(tolerance_s * 1e9)
        self.edges: dict[tuple[str, str], _Edge] = {}
        self.skipped_backwards: dict[tuple[str, str], int] = {}
        self._pending: dict[tuple[str, str, bool], list[tuple[NDArray[np.int64], FloatArray, FloatArray]]] = {}

    def add(
        self,
        parent: str,
        child: str,
        stamps_ns: NDArray[np.int64],
        translation: FloatArray,
        rotation: FloatArray,
        static: bool = False,
    ) -> None:
        """Queue samples of an edge: stamps (M,) ns, translation (M, 3) m, rotation (M, 4) x, y, z, w."""
        key = (strip_frame(parent), strip_frame(child), static)
        self._pending.setdefault(key, []).append(
            (
                np.asarray(stamps_ns, np.int64).reshape(-1),
                np.asarray(translation, np.float64).reshape(-1, 3),
                np.asarray(rotation, np.float64).reshape(-1, 4),
            )
        )

    def finalize(self) -> None:
        """Sort, de-duplicate and store the queued samples. Samples whose stamps go backwards in
        recording order are dropped and counted in :attr:`skipped_backwards`."""
        for (parent, child, static), parts in self._pending.items():
            stamps = np.concatenate([p[0] for p in parts])
            trans = np.concatenate([p[1] for p in parts])
            rot = _normalise(np.concatenate([p[2] for p in parts]))
            if static:
                self.edges[(parent, child)] = _Edge(stamps[-1:], trans[-1:], rot[-1:], True)
                continue
            running = np.maximum.accumulate(stamps)
            forward = stamps >= running  # drop samples older than one already received
            if (~forward).any():
                self.skipped_backwards[(parent, child)] = int((~forward).sum())
            stamps, trans, rot = stamps[forward], trans[forward], rot[forward]
            stamps, first = np.unique(stamps, return_index=True)
            if (parent, child) in self.edges and self.edges[(parent, child)].static:
                continue  # a static transform wins over a dynamic one with the same edge
            self.edges[(parent, child)] = _Edge(stamps, trans[first], rot[first], False)
        self._pending.clear()

    @property
    def frames(self) -> set[str]:
        """Every frame id mentioned."""
        return {f for edge in self.edges for f in edge}

    def describe(self) -> str:
        """``parent->child`` of every edge, for error messages."""
        return (
            ", ".join(f"{p}->{c}{' (static)' if e.static else ''}" for (p, c), e in sorted(self.edges.items()))
            or "none"
        )

    def path(self, source: str, target: str) -> list[tuple[tuple[str, str], bool]] | None:
        """Edges from ``source`` to ``target``: [(edge key, forward = parent->child)]; None: unconnected."""
        source, target = strip_frame(source), strip_frame(target)
        if source == target:
            return []
        neighbours: dict[str, list[tuple[str, tuple[str, str], bool]]] = {}
        for parent, child in self.edges:
            neighbours.setdefault(parent, []).append((child, (parent, child), True))
            neighbours.setdefault(child, []).append((parent, (parent, child), False))
        previous: dict[str, tuple[str, tuple[str, str], bool]] = {}
        queue = deque([source])
        seen = {source}
        while queue:
            frame = queue.popleft()
            if frame == target:
                steps: list[tuple[tuple[str, str], bool]] = []
                while frame != source:
                    prev, key, forward = previous[frame]
                    steps.append((key, forward))
                    frame = prev
                return steps[::-1]
            for nxt, key, forward in neighbours.get(frame, []):
                if nxt not in seen:
                    seen.add(nxt)
                    previous[nxt] = (frame, key, forward)
                    queue.append(nxt)
        return None

    def connects(self, source: str, target: str) -> bool:
        """Whether a chain of transforms links the two frames."""
        return self.path(source, target) is not None

    def lookup(
        self, parent: str, child: str, times_ns: NDArray[np.int64], where: str = "tf"
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """The pose of ``child`` in ``parent`` at each time.

        Args:
            times_ns: (K,) int64 ns.
            where: names the recording in errors.

        Returns:
            translation (K, 3) m in ``parent``, rotation (K, 4) x, y, z, w, covered (K,) bool
            (False where a dynamic edge has no sample within the tolerance).

        Raises:
            DataError: no chain of transforms links the two frames.
        """
        steps = self.path(parent, child)
        if steps is None:
            raise DataError(
                f"{where}: no transform chain from {strip_frame(parent)!r} to {strip_frame(child)!r} "
                f"(the tf tree has {self.describe()})"
            )
        times = np.asarray(times_ns, np.int64).reshape(-1)
        k = len(times)
        t = np.zeros((k, 3))
        q = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (k, 1))
        covered = np.ones(k, bool)
        for key, forward in steps:
            et, eq, ok = self.edges[key].at(times, self.tolerance_ns)
            if not forward:  # walking up an edge: its inverse
                eq = quat_conjugate(eq)
                et = -quat_rotate(eq, et)
            t = t + quat_rotate(q, et)
            q = _normalise(quat_multiply(q, eq))
            covered &= ok
        return t, q, covered

    def planar_pose(
        self, parent: str, child: str, times_ns: NDArray[np.int64], where: str = "tf"
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """(K, 3) x m, y m, yaw rad of ``child`` in ``parent``, and (K,) covered; see :meth:`lookup`."""
        t, q, covered = self.lookup(parent, child, times_ns, where)
        return np.stack([t[:, 0], t[:, 1], yaw_of(q)], axis=-1), covered
