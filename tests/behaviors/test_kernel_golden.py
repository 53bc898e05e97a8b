"""The ORCA and SFM kernels reproduce, bit for bit, the trajectories recorded before their refactor.

Issue 16 moved the ORCA kernel from 24 positional arrays and a parameter vector read by position
to named structures, and SFM's parameters to one named record. Behaviour had to stay the same to
the last bit, so ``data/kernel_golden.npz`` holds pedestrian (and robot) positions and velocities of
the scenes below, written by this module (``python tests/behaviors/test_kernel_golden.py --write``)
at the commit named in the file's ``commit`` entry, the last one with the positional kernels. The
test replays the same scenes with the current code and compares with ``np.array_equal``.

The scenes cover every branch the refactor touched: obstacles (polygons, circles, room walls, a
scene without any), several environments of different sizes in one batch, robots under each
``robot_mode``, the ORCA robot policy (robots solved as agents), dense overlapping crowds (ORCA's
fallback program) and both SFM integrations. The SFM scenes pin ``force_tolerance=0`` (every pair
within the cut-off, as recorded): the default since issue 13 skips negligible pairs. Regenerate the
file only when a behaviour change is intended, and say so in the commit.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pedsimkit.core.geometry import circle_polygon
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.policies.orca_robot import OrcaRobot

GOLDEN = Path(__file__).parent / "data" / "kernel_golden.npz"
STEPS = 12


def _crowd(rng: np.random.Generator, n: int, behavior: str, obstacles: bool, spacing: float = 0.71) -> Scene:
    """n pedestrians at random free places (at least ``spacing`` m apart), obstacles if asked."""
    scene = Scene(bounds=(-6.0, -6.0, 6.0, 6.0) if obstacles else None)
    if obstacles:
        scene.polygons.append(circle_polygon(np.array([-2.0, 1.5]), 0.9, 5))
        scene.polygons.append(np.array([[1.0, -3.0], [2.5, -3.2], [2.0, -1.8]]))
        scene.circles.append((2.0, 2.0, 0.7))
    while len(scene.pedestrians) < n:
        p = rng.uniform(-5.5, 5.5, 2)
        if scene.obstacle_overlap(p, 0.3) or any(np.hypot(*(p - q.position)) < spacing for q in scene.pedestrians):
            continue
        scene.pedestrians.append(
            PedestrianSpec(
                position=tuple(p),
                goal=tuple(-p + rng.uniform(-0.5, 0.5, 2)),
                behavior=behavior,
                radius=float(rng.uniform(0.25, 0.35)),
                max_speed=float(rng.uniform(0.8, 1.3)),
            )
        )
    return scene


def _with_robots(scene: Scene) -> Scene:
    scene.robots = [RobotSpec((-4.5, 0.2), (4.5, 0.0)), RobotSpec((0.3, -4.5), (0.0, 4.5))]
    return scene


def _world(scenes: list[Scene], behavior: str, params: dict[str, Any], kinematics: str = "unicycle") -> World:
    for scene in scenes:
        scene.behavior_params = {behavior: dict(params)}
    return World(scenes, WorldConfig(dt=0.1, kinematics=kinematics), seed=0)  # type: ignore[arg-type]  # Literal


def _record(world: World, robot_policy: OrcaRobot | None = None) -> dict[str, np.ndarray]:
    """Positions and velocities (STEPS + 1, E, N or R, 2) of pedestrians and robots, m and m/s."""
    frames: dict[str, list[np.ndarray]] = {"ped_pos": [], "ped_vel": [], "robot_pos": []}
    for step in range(STEPS + 1):
        st = world.state
        frames["ped_pos"].append(st.pedestrians.position.copy())
        frames["ped_vel"].append(st.pedestrians.velocity.copy())
        frames["robot_pos"].append(st.robots.position.copy())
        if step < STEPS:
            world.step(None if robot_policy is None else robot_policy.act({}, st))
    return {k: np.stack(v) for k, v in frames.items()}


def _orca_batch() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(160)
    scenes = [_crowd(rng, 14, "orca", True), _crowd(rng, 6, "orca", False), _crowd(rng, 20, "orca", True)]
    return _record(_world(scenes, "orca", {"max_neighbors": 6, "neighbor_dist": 6.0}))


def _orca_dense() -> dict[str, np.ndarray]:
    """Overlapping, squeezed walkers: the infeasible case and ORCA's fallback program."""
    rng = np.random.default_rng(161)
    world = _world([_crowd(rng, 30, "orca", False)], "orca", {"time_horizon": 2.0, "max_neighbors": 16})
    world.state.pedestrians.position *= 0.6  # squeezed until neighbours overlap
    return _record(world)


def _orca_robots(mode: str) -> Callable[[], dict[str, np.ndarray]]:
    def run() -> dict[str, np.ndarray]:
        scene = _with_robots(_crowd(np.random.default_rng(162), 12, "orca", True))
        return _record(_world([scene], "orca", {"robot_mode": mode}, kinematics="holonomic"), OrcaRobot({}))

    return run


def _sfm(integration: str) -> Callable[[], dict[str, np.ndarray]]:
    def run() -> dict[str, np.ndarray]:
        rng = np.random.default_rng(163)
        scenes = [_with_robots(_crowd(rng, 16, "sfm", True)), _crowd(rng, 5, "sfm", False)]
        # force_tolerance 0: every pair within the cut-off, the kernel's exact path of the recording.
        params = {
            "integration": integration,
            "obstacle_radius": 0.2 if integration == "pedsim" else None,
            "force_tolerance": 0.0,
        }
        return _record(_world(scenes, "sfm", params))

    return run


CASES: dict[str, Callable[[], dict[str, np.ndarray]]] = {
    "orca_batch": _orca_batch,
    "orca_dense": _orca_dense,
    "orca_robots_reciprocal": _orca_robots("reciprocal"),
    "orca_robots_avoid": _orca_robots("avoid"),
    "orca_robots_ignore": _orca_robots("ignore"),
    "sfm_relaxation": _sfm("relaxation"),
    "sfm_pedsim": _sfm("pedsim"),
}


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("case", sorted(CASES))
def test_trajectories_equal_the_recording_bit_for_bit(golden: dict[str, np.ndarray], case: str) -> None:
    recorded = CASES[case]()
    for key, value in recorded.items():
        expected = golden[f"{case}/{key}"]
        assert value.shape == expected.shape, (case, key)
        assert np.array_equal(value, expected), f"{case}/{key}: max |diff| {np.abs(value - expected).max()}"
    # The recording is a real walk, not a standing crowd (1.2 s; libpedsim's integration walks at
    # most 2 dt v_max = 0.26 m/s here).
    assert np.abs(recorded["ped_pos"][-1] - recorded["ped_pos"][0]).max() > 0.25


def _write() -> None:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    arrays = {f"{case}/{key}": value for case, run in CASES.items() for key, value in run().items()}
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, commit=np.array(commit), **arrays)
    print(f"wrote {GOLDEN} ({len(arrays)} arrays) at {commit}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/behaviors/test_kernel_golden.py --write")
    _write()
