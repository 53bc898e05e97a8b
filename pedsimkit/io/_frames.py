"""Frames of the dataset: robot motion, tracks and both ego maps at a regular clock.

The world frame is ``options.world_frame`` (odometry, ``odom``); when the recording holds no
transform involving it and no odometry, the robot is taken as standing at the origin and the
robot frame doubles as the world frame ("identity" pose source, with a warning).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.geometry import wrap_angle
from pedsimkit.errors import DataError
from pedsimkit.io._extract import CommandLog, OdometryLog, ScanLog, TrackLog
from pedsimkit.io._tf import TransformBuffer, quat_rotate, strip_frame, yaw_quaternion
from pedsimkit.sensors.maps import (
    goal_in_robot_frame,
    rasterize_pedestrian_map,
    rasterize_sensor_map,
    rotate_to_robot_frame,
    to_robot_frame,
)

if TYPE_CHECKING:
    from pedsimkit.io._importer import ImportOptions

__all__ = ["FrameBuilder", "tracks_at"]

FloatArray = NDArray[np.float64]
_CHUNK = 256  # frames per map batch: bounds memory at (chunk, beams) points


def tracks_at(
    log: TrackLog, times: NDArray[np.int64], max_age_ns: int
) -> tuple[NDArray[np.int64], FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
    """The tracks at each frame time, interpolated between the two track messages around it.

    A track in the latest message at or before ``t`` (no older than ``max_age_ns``) is placed
    by linear interpolation towards the same id in the next message, or held where the next
    message lacks it.

    Returns:
        ids (T, P) int64 (-1 padding), positions (T, P, 2) m, velocities (T, P, 2) m/s (frame of
        the log's rows), occluded (T, P) bool, mask (T, P) bool.
    """
    stamps, starts = log.stamps, log.starts
    m = len(stamps)
    a = np.searchsorted(stamps, times, side="right") - 1
    ok = (a >= 0) & (times - stamps[np.maximum(a, 0)] <= max_age_ns) if m else np.zeros(len(times), bool)
    a = np.where(ok, a, 0)
    counts = np.where(ok, starts[a + 1] - starts[a], 0) if m else np.zeros(len(times), np.int64)
    p = int(counts.max(initial=0))
    t_count = len(times)
    ids = np.full((t_count, p), -1, np.int64)
    pos = np.zeros((t_count, p, 2))
    vel = np.zeros((t_count, p, 2))
    occ = np.zeros((t_count, p), bool)
    if p == 0:
        return ids, pos, vel, occ, ids >= 0
    frame_of = np.repeat(np.arange(t_count), counts)
    slot = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = starts[a][frame_of] + slot
    row_pos, row_vel = log.positions[rows], log.velocities[rows]
    # Partner rows: the same id in message a + 1, found through sorted (message, id-rank) keys.
    uniq, rank = np.unique(log.ids, return_inverse=True)
    msg_of_row = np.repeat(np.arange(m), np.diff(starts))
    keys = msg_of_row * len(uniq) + rank
    order = np.argsort(keys, kind="stable")
    b = a[frame_of] + 1
    want = b * len(uniq) + rank[rows]
    hit = np.searchsorted(keys[order], want)
    hit = np.minimum(hit, len(keys) - 1)
    found = (keys[order][hit] == want) & (b < m)
    partner = order[hit]
    span = (stamps[np.minimum(b, m - 1)] - stamps[a[frame_of]]).astype(np.float64)
    w = np.where(found & (span > 0), (times[frame_of] - stamps[a[frame_of]]) / np.where(span > 0, span, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)[:, None]
    ids[frame_of, slot] = log.ids[rows]
    pos[frame_of, slot] = row_pos + w * np.where(found[:, None], log.positions[partner] - row_pos, 0.0)
    vel[frame_of, slot] = row_vel + w * np.where(found[:, None], log.velocities[partner] - row_vel, 0.0)
    occ[frame_of, slot] = log.occluded[rows]
    return ids, pos, vel, occ, ids >= 0


class FrameBuilder:
    """Computes every array of the dataset from the logs of one recording."""

    def __init__(
        self,
        label: str,
        options: ImportOptions,
        tracks: TrackLog | None,
        scans: dict[str, ScanLog],
        odom: OdometryLog | None,
        cmd: CommandLog | None,
        tf: TransformBuffer,
        warnings: list[str],
    ) -> None:
        self.label, self.options = label, options
        self.tracks, self.scans, self.odom, self.cmd, self.tf = tracks, scans, odom, cmd, tf
        self.warnings = warnings
        self.world, self.base = strip_frame(options.world_frame), strip_frame(options.base_frame)
        self.max_age_ns = round(options.max_age_s * 1e9)
        self.clock = ""
        self.start_ns = 0
        self.pose_source = "tf"
        self.velocity_source = "tf differences"
        self.dropped_scanless = 0

    # -- clock and transforms ------------------------------------------------------------------
    def _frame_times(self) -> NDArray[np.int64]:
        if self.tracks is not None and len(self.tracks.stamps):
            self.clock, stamps = "tracks", self.tracks.stamps
        else:
            laser = next((log for log in self.scans.values() if len(log.stamps)), None)
            if laser is None:
                raise DataError(f"{self.label}: no track or laser message to place frames at")
            self.clock, stamps = laser.topic, laser.stamps
            if self.tracks is not None:
                self.warnings.append(f"{self.label}: the track topic has no messages; frames follow {laser.topic}")
        if self.options.rate_hz <= 0:
            return np.unique(stamps)
        step = 1e9 / self.options.rate_hz
        count = int(np.floor((stamps[-1] - stamps[0]) / step + 1e-9)) + 1
        placed: NDArray[np.int64] = stamps[0] + np.round(np.arange(count) * step).astype(np.int64)
        return placed

    def _setup_transforms(self) -> None:
        """Odometry as the world->base edge where tf lacks it; laser mounts from the options; pose source."""
        tf, o = self.tf, self.odom
        if o is not None and len(o.stamps) and not tf.connects(self.world, self.base):
            tf.add(o.frame or self.world, o.child or self.base, o.stamps, o.translation, o.rotation)
            tf.finalize()
            self.pose_source = "odometry"
            if not tf.connects(self.world, self.base) and o.frame and tf.connects(o.frame, self.base):
                self.warnings.append(
                    f"{self.label}: odometry is in {o.frame!r}, not {self.world!r}: "
                    f"using {o.frame!r} as the world frame"
                )
                self.world = o.frame
        if self.options.laser_mount is not None:
            x, y, yaw_deg = self.options.laser_mount
            for log in self.scans.values():
                if log.frame and log.frame != self.base and not tf.connects(self.base, log.frame):
                    tf.add(
                        self.base,
                        log.frame,
                        np.zeros(1, np.int64),
                        np.array([[x, y, 0.0]]),
                        yaw_quaternion(np.array([np.deg2rad(yaw_deg)])),
                        static=True,
                    )
            tf.finalize()
        if not tf.connects(self.world, self.base) and self.world not in tf.frames:
            self.pose_source = "identity"
            empty = ", pedestrian map empty" if self.tracks is None else ""
            self.warnings.append(
                f"{self.label}: no tf for {self.world!r} and no odometry: the robot is taken as standing "
                f"at the origin (robot pose identity{empty})"
            )

    def _root(self) -> str:
        return self.base if self.pose_source == "identity" else self.world

    def _to_root(
        self, frame: str, times: NDArray[np.int64], what: str
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Transform of ``frame`` in the world (or, without a pose, the robot) frame at each time."""
        root = self._root()
        k = len(times)
        identity = (np.zeros((k, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (k, 1)), np.ones(k, bool))
        if frame in ("", root) or (self.pose_source == "identity" and frame == self.world):
            return identity
        if self.pose_source == "identity" and not self.tf.connects(root, frame):
            self.warnings.append(
                f"{self.label}: {what}: no transform from {frame!r} to {root!r}; taken as the robot frame"
            )
            return identity
        try:
            return self.tf.lookup(root, frame, times, self.label)
        except DataError as exc:
            hint = " (pass --laser-mount X,Y,YAW_DEG if the mount is only in the URDF)" if "laser" in what else ""
            raise DataError(f"{exc}{hint} [{what}]") from None

    # -- robot motion --------------------------------------------------------------------------
    def _robot_pose(self, times: NDArray[np.int64]) -> tuple[FloatArray, NDArray[np.bool_]]:
        if self.pose_source == "identity":
            return np.zeros((len(times), 3)), np.ones(len(times), bool)
        try:
            return self.tf.planar_pose(self.world, self.base, times, self.label)
        except DataError as exc:
            raise DataError(f"{exc}; check --odom-frame / --base-frame / --odom-topic") from None

    def _velocity(self, times: NDArray[np.int64], pose: FloatArray) -> FloatArray:
        if self.odom is not None and len(self.odom.stamps) and self.pose_source != "identity":
            self.velocity_source = "odometry twist"
            s = self.odom.stamps.astype(np.float64)
            t = times.astype(np.float64)
            return np.stack([np.interp(t, s, self.odom.twist[:, 0]), np.interp(t, s, self.odom.twist[:, 1])], -1)
        if len(times) < 2 or self.pose_source == "identity":
            self.velocity_source = "none" if self.pose_source == "identity" else self.velocity_source
            return np.zeros((len(times), 2))
        t = (times - times[0]) * 1e-9
        dx, dy = np.gradient(pose[:, 0], t), np.gradient(pose[:, 1], t)
        yaw = pose[:, 2]
        v = dx * np.cos(yaw) + dy * np.sin(yaw)
        return np.stack([v, np.gradient(np.unwrap(yaw), t)], axis=-1)

    def _commands(self, times: NDArray[np.int64]) -> FloatArray:
        out = np.full((len(times), 2), np.nan)
        c = self.cmd
        if c is None or not len(c.stamps):
            return out
        m = np.searchsorted(c.stamps, times, side="right") - 1
        ok = (m >= 0) & (times - c.stamps[np.maximum(m, 0)] <= self.max_age_ns)
        out[ok] = c.values[m[ok]]
        return out

    def _goal(self, times: NDArray[np.int64], pose: FloatArray) -> tuple[FloatArray, NDArray[np.float32]]:
        ahead = np.minimum(times + round(self.options.goal_horizon_s * 1e9), times[-1])
        goal_pose = pose[np.searchsorted(times, ahead, side="left")].copy()
        exact = np.isin(ahead, times)
        if (~exact).any() and self.pose_source != "identity":  # between frames: ask the tf directly
            goal_pose[~exact], _ = self.tf.planar_pose(self.world, self.base, ahead[~exact], self.label)
        return goal_pose, goal_in_robot_frame(pose[:, :2], pose[:, 2], goal_pose[:, :2], goal_pose[:, 2])

    # -- tracks and maps -----------------------------------------------------------------------
    def _tracks_in_world(self) -> None:
        """Move track rows from their message frames to the world frame (in place)."""
        log = self.tracks
        if log is None or not len(log.stamps):
            return
        frames = np.asarray(log.frames)
        for frame in sorted(set(log.frames)):
            msgs = np.flatnonzero(frames == frame)
            t, q, _ = self._to_root(frame, log.stamps[msgs], "tracks")
            if np.allclose(q, [0, 0, 0, 1]) and not t.any():
                continue
            counts = np.diff(log.starts)[msgs]
            per_row = np.repeat(np.arange(len(msgs)), counts)
            rows = (
                np.repeat(log.starts[msgs], counts)
                + np.arange(counts.sum())
                - np.repeat(np.cumsum(counts) - counts, counts)
            )
            qr, tr = q[per_row], t[per_row]
            pos3 = np.concatenate([log.positions[rows], np.zeros((len(rows), 1))], axis=1)
            vel3 = np.concatenate([log.velocities[rows], np.zeros((len(rows), 1))], axis=1)
            log.positions[rows] = (quat_rotate(qr, pos3) + tr)[:, :2]
            log.velocities[rows] = quat_rotate(qr, vel3)[:, :2]

    def _scan_points(
        self, times: NDArray[np.int64], pose: FloatArray
    ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
        """Robot-frame end points (K, B, 2) and valid (K, B) of each laser's latest scan; has_laser (K,)."""
        k = len(times)
        parts, valid, has = [], [], np.zeros(k, bool)
        for log in self.scans.values():
            if not len(log.stamps):
                continue
            m = np.searchsorted(log.stamps, times, side="right") - 1
            mm = np.maximum(m, 0)
            t, q, covered = self._laser_tf[log.topic]
            ok = (m >= 0) & (times - log.stamps[mm] <= self.max_age_ns) & covered[mm]
            local, ok_beams = log.points(mm)
            pts = np.concatenate([local, np.zeros((*local.shape[:2], 1))], axis=-1)
            world = quat_rotate(q[mm][:, None, :], pts)[..., :2] + t[mm][:, None, :2]
            parts.append(to_robot_frame(world, pose[:, :2], pose[:, 2]))
            valid.append(ok_beams & ok[:, None])
            has |= ok
        if not parts:
            return np.zeros((k, 0, 2)), np.zeros((k, 0), bool), has
        return np.concatenate(parts, axis=1), np.concatenate(valid, axis=1), has

    def _maps(
        self,
        times: NDArray[np.int64],
        pose: FloatArray,
        robot_vel: FloatArray,
        track_pos: FloatArray,
        track_vel: FloatArray,
        drawn: NDArray[np.bool_],
    ) -> dict[str, Any]:
        o, geometry = self.options, self.options.geometry()
        k, size = len(times), geometry.size
        sensor = np.zeros((k, 1, size, size), np.float32)
        ped = np.zeros((k, 3, size, size), np.float32)
        has_laser = np.zeros(k, bool)
        beams = sum(log.ranges.shape[1] for log in self.scans.values() if len(log.stamps))
        laser_points = np.full((k, beams, 2), np.nan, np.float32)
        heading = np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)
        for lo in range(0, k, _CHUNK):
            sl = slice(lo, min(lo + _CHUNK, k))
            pts, valid, has = self._scan_points(times[sl], pose[sl])
            has_laser[sl] = has
            # A frame without a scan still shows the robot's footprint, as the simulator draws it.
            sensor[sl] = rasterize_sensor_map(
                np.where(has[:, None, None], pts, 0.0),
                valid & has[:, None],
                geometry,
                o.footprint_radius,
                o.inflation_radius,
            )
            laser_points[sl] = np.where((valid & has[:, None])[..., None], pts, np.nan)
            if track_pos.shape[1]:
                rel = (
                    track_vel[sl] - (robot_vel[sl, :1] * heading[sl])[:, None, :]
                    if o.relative_velocity
                    else track_vel[sl]
                )
                ped[sl] = rasterize_pedestrian_map(
                    to_robot_frame(track_pos[sl], pose[sl, :2], pose[sl, 2]),
                    rotate_to_robot_frame(rel, pose[sl, 2]),
                    drawn[sl],
                    geometry,
                    o.pedestrian_radius,
                    o.scale,
                )
        return {"sensor_map": sensor, "ped_map": ped, "has_laser": has_laser, "laser_points": laser_points}

    def frame_info(self) -> dict[str, Any]:
        """Frame ids used, for the dataset's meta."""
        return {
            "world": self._root(),
            "robot": self.base,
            "tracks": sorted(set(self.tracks.frames)) if self.tracks is not None and len(self.tracks.stamps) else [],
            "lasers": {t: log.frame for t, log in self.scans.items()},
        }

    def build(self) -> dict[str, Any]:
        """Every array of the dataset (keys of :data:`~pedsimkit.io._dataset.DATASET_KEYS`)."""
        times = self._frame_times()
        self._setup_transforms()
        pose, covered = self._robot_pose(times)
        if not covered.all():
            dropped = int((~covered).sum())
            if dropped == len(times):
                raise DataError(
                    f"{self.label}: no frame lies within the time range of the tf {self.world}->{self.base}"
                )
            self.warnings.append(f"{self.label}: skipped {dropped} frames outside the time range of the robot pose")
            times, pose = times[covered], pose[covered]
        self.start_ns = int(times[0])
        self._tracks_in_world()
        self._laser_tf = {t: self._to_root(log.frame, log.stamps, f"laser {t}") for t, log in self.scans.items()}
        robot_vel = self._velocity(times, pose)
        goal_pose, goal = self._goal(times, pose)
        if self.tracks is not None:
            ids, tpos, tvel, tocc, tmask = tracks_at(self.tracks, times, self.max_age_ns)
        else:
            ids, tpos, tvel = (
                np.full((len(times), 0), -1, np.int64),
                np.zeros((len(times), 0, 2)),
                np.zeros((len(times), 0, 2)),
            )
            tocc = tmask = np.zeros((len(times), 0), bool)
        drawn = tmask & (~tocc | self.options.keep_occluded)
        maps = self._maps(times, pose, robot_vel, tpos, tvel, drawn)
        pose = pose.copy()
        pose[:, 2] = wrap_angle(pose[:, 2])
        out = {
            "time": (times - times[0]) * 1e-9,
            "stamp_ns": times.astype(np.int64),
            "robot_pose": pose,
            "robot_velocity": robot_vel,
            "cmd_vel": self._commands(times),
            "goal": goal,
            "goal_pose": goal_pose,
            **maps,
            "track_ids": ids,
            "track_positions": tpos,
            "track_velocities": tvel,
            "track_occluded": tocc,
            "track_mask": tmask,
        }
        return self._scanless(out)

    def _scanless(self, out: dict[str, Any]) -> dict[str, Any]:
        """Warn with counts about frames without a scan (when the recording has lasers); drop them on request."""
        has = out["has_laser"]
        if not self.scans or has.all():
            return out
        missing, total = int((~has).sum()), len(has)
        if self.options.drop_scanless:
            if missing == total:
                raise DataError(f"{self.label}: no frame has a laser scan; nothing is left with --drop-scanless")
            out = {key: value[has] for key, value in out.items()}
            self.start_ns = int(out["stamp_ns"][0])
            out["time"] = (out["stamp_ns"] - out["stamp_ns"][0]) * 1e-9
            self.dropped_scanless = missing
            self.warnings.append(f"{self.label}: dropped {missing} of {total} frames without a laser scan")
        else:
            age = self.options.max_age_s
            self.warnings.append(
                f"{self.label}: {missing} of {total} frames have no laser scan (none within {age:g} s): their "
                "sensor maps hold only the robot footprint (--drop-scanless drops them)"
            )
        return out
