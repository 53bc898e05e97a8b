"""Cost of the stock sensors per batched step, and the map rasteriser candidates compared.

Usage::

    python benchmarks/bench_sensors.py            # E = 1, 16, 64, 256 envs of the `random` scenario
    python benchmarks/bench_sensors.py --envs 64 --repeats 9

Every figure is the best of ``--repeats`` rounds of ``--calls`` calls (the machine is shared; the
best round is the least disturbed), after one warm-up call that also compiles the numba kernels.
The rasteriser table times three ways to build the maps of all E x R robots of the 64-env batch:
the numba kernels pedsimkit uses, batched numpy, and OpenCV called once per robot (the authors'
OpenCV simulator's approach), and says how many cells each agrees with the numba maps.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from pedsimkit.core import World
from pedsimkit.core.scenarios import make_scene
from pedsimkit.sensors import Laser, PedestrianMap, SensorMap, TargetPose
from pedsimkit.sensors.maps import MapGeometry, rasterize_pedestrian_map, rasterize_sensor_map, to_robot_frame


def best_ms(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Best per-call wall time, ms."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e3


def make_world(envs: int, seed: int = 0) -> World:
    rng = np.random.default_rng(seed)
    return World([make_scene("random", rng, "static") for _ in range(envs)], seed=seed)


def sensor_table(env_counts: list[int], calls: int, repeats: int) -> None:
    sensors = {"laser": Laser(), "sensor-map": SensorMap(), "ped-map": PedestrianMap(), "goal": TargetPose()}
    print(
        "## Sensor cost per batched step (random scenario: 2 robots, 4 pedestrians, 4 obstacles, 11 m room)\n"
    )
    print(
        "| envs | robots | "
        + " | ".join(f"{n} ms" for n in sensors)
        + " | maps+goal ms | all ms | all µs/robot |"
    )
    print("|---:|---:|" + "---:|" * (len(sensors) + 3))
    for envs in env_counts:
        w = make_world(envs)
        st, ctx = w.state, w.context
        robots = int(st.robots.present.sum())
        cost = {
            n: best_ms(lambda s=s, st=st, ctx=ctx: s.observe(st, ctx), calls, repeats)
            for n, s in sensors.items()
        }
        maps_goal = cost["sensor-map"] + cost["ped-map"] + cost["goal"]
        total = sum(cost.values())
        cells = " | ".join(f"{cost[n]:.3f}" for n in sensors)
        print(f"| {envs} | {robots} | {cells} | {maps_goal:.3f} | {total:.3f} | {1e3 * total / robots:.1f} |")
    print()


# --- rasteriser candidates -------------------------------------------------------------------


def sensor_map_numpy(points: np.ndarray, valid: np.ndarray, g: MapGeometry, footprint: float) -> np.ndarray:
    """Batched numpy: one fancy-index assignment for every hit of every robot, then the footprint mask."""
    k = points.shape[0]
    rows, cols = g.cell_of(points)
    keep = valid & g.contains(rows, cols)
    out = np.zeros((k, 1, g.size, g.size), np.float32)
    kk = np.broadcast_to(np.arange(k)[:, None], rows.shape)
    out[kk[keep], 0, rows[keep], cols[keep]] = 1.0
    foot = np.linalg.norm(g.cell_centers(), axis=-1) <= footprint
    out[:, 0] = np.maximum(out[:, 0], foot)
    return out


def sensor_map_cv2(points: np.ndarray, valid: np.ndarray, g: MapGeometry, footprint: float) -> np.ndarray:
    """OpenCV once per robot: mark the hits, draw the footprint with cv2.circle (sub-pixel, shift 4)."""
    out = np.zeros((points.shape[0], 1, g.size, g.size), np.float32)
    rows_all, cols_all = g.cell_of(points)
    a = g.affine
    centre = (round((a[1, 2] - 0.5) * 16), round((a[0, 2] - 0.5) * 16))  # cv2 (x=col, y=row)
    radius = round(footprint / g.resolution * 16)
    for k in range(points.shape[0]):
        img = np.zeros((g.size, g.size), np.uint8)
        r, c = rows_all[k], cols_all[k]
        keep = valid[k] & (r >= 0) & (r < g.size) & (c >= 0) & (c < g.size)
        img[r[keep], c[keep]] = 1
        cv2.circle(img, centre, radius, 1, thickness=-1, lineType=cv2.LINE_8, shift=4)
        out[k, 0] = img
    return out


def ped_map_numpy(
    pos: np.ndarray, vel: np.ndarray, valid: np.ndarray, g: MapGeometry, radius: float
) -> np.ndarray:
    """Batched numpy: distance of every cell centre to every pedestrian, nearest covering one wins."""
    centres = g.cell_centers()  # (H, W, 2)
    d_sq = np.sum((centres[None, None] - pos[:, :, None, None, :]) ** 2, axis=-1)  # (K, P, H, W)
    d_sq = np.where(valid[:, :, None, None], d_sq, np.inf)
    nearest = np.argmin(d_sq, axis=1)  # (K, H, W)
    covered = np.take_along_axis(d_sq, nearest[:, None], axis=1)[:, 0] <= radius * radius
    v = np.clip(vel / 0.5, -1.0, 1.0)
    picked = np.take_along_axis(v[:, :, None, None, :], nearest[:, None, :, :, None], axis=1)[:, 0]
    out = np.zeros((pos.shape[0], 3, g.size, g.size), np.float32)
    out[:, 0] = covered
    out[:, 1] = np.where(covered, picked[..., 0], 0.0)
    out[:, 2] = np.where(covered, picked[..., 1], 0.0)
    return out


def ped_map_cv2(
    pos: np.ndarray, vel: np.ndarray, valid: np.ndarray, g: MapGeometry, radius: float
) -> np.ndarray:
    """OpenCV once per pedestrian per robot: a 3-channel float disc (1, vx, vy), drawn farthest first."""
    out = np.zeros((pos.shape[0], 3, g.size, g.size), np.float32)
    a = g.affine
    cells = pos @ a[:, :2].T + a[:, 2]  # (K, P, 2) fractional (row, col)
    v = np.clip(vel / 0.5, -1.0, 1.0)
    r_px = round(radius / g.resolution * 16)
    order = np.argsort(-np.linalg.norm(pos, axis=-1), axis=1)
    for k in range(pos.shape[0]):
        img = np.zeros((g.size, g.size, 3), np.float32)
        for p in order[k]:
            if not valid[k, p]:
                continue
            centre = (round((cells[k, p, 1] - 0.5) * 16), round((cells[k, p, 0] - 0.5) * 16))
            colour = (1.0, float(v[k, p, 0]), float(v[k, p, 1]))
            cv2.circle(img, centre, r_px, colour, thickness=-1, lineType=cv2.LINE_8, shift=4)
        out[k] = img.transpose(2, 0, 1)
    return out


def raster_table(envs: int, calls: int, repeats: int) -> None:
    w = make_world(envs)
    st, ctx = w.state, w.context
    e, r = st.robots.valid.shape
    g = MapGeometry()
    laser = Laser()
    ranges = laser.observe(st, ctx).astype(np.float64)
    points = laser.scanner.points_robot_frame(ranges).reshape(e * r, -1, 2)
    valid = (ranges < 10.0).reshape(e * r, -1)
    p = st.pedestrians
    pos = to_robot_frame(p.position[:, None], st.robots.position, st.robots.heading).reshape(e * r, -1, 2)
    rng = np.random.default_rng(0)
    vel = rng.uniform(-0.5, 0.5, pos.shape)
    pvalid = np.broadcast_to(p.valid[:, None], (e, r, p.valid.shape[1])).reshape(e * r, -1)
    ref_s = rasterize_sensor_map(points, valid, g, 0.17)
    ref_p = rasterize_pedestrian_map(pos, vel, pvalid, g, 0.3)
    rows = [
        ("sensor map", "numba (pedsimkit)", lambda: rasterize_sensor_map(points, valid, g, 0.17), ref_s),
        ("sensor map", "numpy batched", lambda: sensor_map_numpy(points, valid, g, 0.17), ref_s),
        ("sensor map", "cv2 per robot", lambda: sensor_map_cv2(points, valid, g, 0.17), ref_s),
        ("ped map", "numba (pedsimkit)", lambda: rasterize_pedestrian_map(pos, vel, pvalid, g, 0.3), ref_p),
        ("ped map", "numpy batched", lambda: ped_map_numpy(pos, vel, pvalid, g, 0.3), ref_p),
        ("ped map", "cv2 per robot", lambda: ped_map_cv2(pos, vel, pvalid, g, 0.3), ref_p),
    ]
    k = e * r
    print(
        f"## Rasterisers: all {k} maps of the {envs}-env batch (48 x 48, {points.shape[1]} laser points or "
        f"{pos.shape[1]} pedestrians per robot)\n"
    )
    print("| map | method | ms per batch | µs per robot | cells equal to numba |")
    print("|---|---|---:|---:|---:|")
    for kind, method, fn, ref in rows:
        ms = best_ms(fn, calls, repeats)
        agree = np.mean(np.isclose(fn(), ref, atol=1e-6))
        print(f"| {kind} | {method} | {ms:.3f} | {1e3 * ms / k:.1f} | {100 * agree:.2f} % |")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="*", default=[1, 16, 64, 256])
    parser.add_argument("--calls", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    sensor_table(args.envs, args.calls, args.repeats)
    raster_table(64, args.calls, args.repeats)


if __name__ == "__main__":
    main()
