"""Step time of the ``orca`` and ``sfm`` behaviours beside RVO2 (pyrvo) and PySocialForce.

Setup (as in /work/shared/notes/libs.md 1a): N pedestrians on a square grid, spacing 1.5 m, ±0.3 m
uniform jitter, goals the point reflection of the starts through their centroid (everyone crosses
the centre); radius 0.3 m, max speed 1.0 m/s, dt 0.1 s; ORCA parameters 10 m / 10 / 5 s / 5 s.
Scenes: one scene of N = 10, 100, 1000 pedestrians, and 64 environments of 10 pedestrians each.

Columns (ms per step, mean over the timed steps, after warm-up steps that hold numba's first call):

- ``solve``: the behaviour's ``compute_velocities`` for all pedestrians of all environments;
- ``step``: the whole ``World.step`` (``solve`` + integration + goals + collision events);
- RVO2 ``do_step``: the C++ step alone; RVO2 ``total``: plus the Python calls that set N preferred
  velocities and read N positions (pyrvo has no array API); 64 environments are 64 simulators;
- PySocialForce ``step``: ``Simulator.step(1)`` (initial velocity 1 m/s toward the goal, dt 0.1 s,
  groups off); its numba JIT is excluded by a warm-up step.

Run: ``python benchmarks/bench_behaviors.py [--steps 50] [--repeat 2]``. Timings are wall-clock on
whatever else the machine is doing; rerun for noise.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scene import PedestrianSpec, Scene
from pedsimkit.core.world import World, WorldConfig

DT = 0.1
RADIUS = 0.3
MAX_SPEED = 1.0
ORCA = {"neighbor_dist": 10.0, "max_neighbors": 10, "time_horizon": 5.0, "time_horizon_obst": 5.0}


@dataclass(frozen=True)
class Case:
    """A benchmark scene: ``envs`` environments of ``per_env`` pedestrians."""

    label: str
    envs: int
    per_env: int
    steps_factor: float = 1.0

    @property
    def agents(self) -> int:
        return self.envs * self.per_env


CASES = [Case("1 x 10", 1, 10), Case("1 x 100", 1, 100), Case("1 x 1000", 1, 1000, 0.5),
         Case("64 x 10", 64, 10)]


def grid_crossing(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Starts (n, 2) m on a jittered 1.5 m grid and goals (n, 2) m reflected through the centroid."""
    side = math.ceil(math.sqrt(n))
    cells = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2)[:n]
    starts = cells * 1.5 + rng.uniform(-0.3, 0.3, (n, 2))
    return starts, 2.0 * starts.mean(axis=0) - starts


def layouts(case: Case) -> list[tuple[np.ndarray, np.ndarray]]:
    """One (starts, goals) per environment, seeded per environment."""
    return [grid_crossing(case.per_env, np.random.default_rng([0, e])) for e in range(case.envs)]


def _preferred(position: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Toward the goal at max speed, never overshooting in one step (what the behaviours use)."""
    to_goal = goal - position
    dist = np.linalg.norm(to_goal, axis=-1)
    return to_goal * (np.minimum(MAX_SPEED, dist / DT) / np.maximum(dist, 1e-12))[:, None]


# --- pedsimkit behaviours ----------------------------------------------------------------------


def time_behavior(name: str, case: Case, steps: int, warmup: int = 2) -> tuple[float, float] | None:
    """(solve ms, step ms) per step of behaviour ``name``, or None when it is not registered."""
    if name not in get_registry().names("behavior"):
        return None
    scenes = [
        Scene(pedestrians=[PedestrianSpec(position=tuple(s), goal=tuple(g), behavior=name, radius=RADIUS,
                                          max_speed=MAX_SPEED) for s, g in zip(starts, goals, strict=True)],
              behavior_params={"orca": ORCA})
        for starts, goals in layouts(case)
    ]
    world = World(scenes, WorldConfig(dt=DT), seed=0)
    behavior = world.behaviors[name]
    solve_times: list[float] = []
    original = behavior.compute_velocities

    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        out = original(*args, **kwargs)
        solve_times.append(time.perf_counter() - start)
        return out

    behavior.compute_velocities = timed  # type: ignore[method-assign]
    for _ in range(warmup):
        world.step()
    solve_times.clear()
    start = time.perf_counter()
    for _ in range(steps):
        world.step()
    total = time.perf_counter() - start
    return 1e3 * float(np.mean(solve_times)), 1e3 * total / steps


# --- RVO2 ----------------------------------------------------------------------------------------


def time_rvo2(case: Case, steps: int) -> tuple[float, float] | None:
    """(do_step ms, total ms) per step over all environments, or None without pyrvo."""
    try:
        import pyrvo
    except ImportError:
        return None
    sims, goals = [], []
    for starts, goal in layouts(case):
        sim = pyrvo.RVOSimulator(DT, ORCA["neighbor_dist"], ORCA["max_neighbors"], ORCA["time_horizon"],
                                 ORCA["time_horizon_obst"], RADIUS, MAX_SPEED)
        for s in starts:
            sim.add_agent(tuple(map(float, s)))
        sims.append((sim, starts.copy()))
        goals.append(goal)
    in_step = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        for (sim, position), goal in zip(sims, goals, strict=True):
            preferred = _preferred(position, goal)
            for i, v in enumerate(preferred.tolist()):
                sim.set_agent_pref_velocity(i, v)
            t0 = time.perf_counter()
            sim.do_step()
            in_step += time.perf_counter() - t0
            position[:] = [sim.get_agent_position(i).to_tuple() for i in range(len(position))]
    total = time.perf_counter() - start
    return 1e3 * in_step / steps, 1e3 * total / steps


# --- PySocialForce -------------------------------------------------------------------------------


@contextlib.contextmanager
def _quiet_pysocialforce() -> Iterator[Any]:
    """Import pysocialforce without its side effects: it writes ``file.log`` into the current
    directory and turns on DEBUG logging on the root logger (numba then floods stderr)."""
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        logging.disable(logging.INFO)  # what its import logs (matplotlib, numba) at DEBUG
        try:
            import pysocialforce
        finally:
            os.chdir(cwd)
            logging.disable(logging.NOTSET)
        for logger in (logging.getLogger(), logging.getLogger("numba"), logging.getLogger("matplotlib")):
            logger.setLevel(logging.WARNING)
        config = Path(tmp) / "bench.toml"
        config.write_text(f"[scene]\nstep_width = {DT}\nenable_group = false\n")
        yield pysocialforce, str(config)


def time_pysocialforce(case: Case, steps: int) -> float | None:
    """ms per step over all environments, JIT excluded; None when pysocialforce is missing."""
    try:
        context = _quiet_pysocialforce()
        psf, config = context.__enter__()
    except ImportError:
        return None
    try:
        sims = []
        for starts, goals in layouts(case):
            to_goal = goals - starts
            velocity = to_goal / np.maximum(np.linalg.norm(to_goal, axis=1, keepdims=True), 1e-12) * MAX_SPEED
            state = np.concatenate([starts, velocity, goals], axis=1)
            sims.append(psf.Simulator(state, config_file=config))
        for sim in sims:
            sim.step(1)  # numba JIT
        start = time.perf_counter()
        for _ in range(steps):
            for sim in sims:
                sim.step(1)
        return 1e3 * (time.perf_counter() - start) / steps
    finally:
        context.__exit__(None, None, None)


# --- report --------------------------------------------------------------------------------------


def _best(fn: Callable[[], Any], repeat: int) -> Any:
    """The run with the smallest first figure among ``repeat`` runs (less disturbed by other load)."""
    results = [fn() for _ in range(repeat)]
    if results[0] is None:
        return None
    return min(results, key=lambda r: r[0] if isinstance(r, tuple) else r)


def _fmt(ms: float | None) -> str:
    return "n/a" if ms is None else f"{ms:.3f}" if ms < 10 else f"{ms:.1f}"


def _rate(ms: float | None, agents: int) -> str:
    return "n/a" if ms is None else f"{agents / (ms * 1e-3):,.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50, help="timed steps per case (half at N = 1000)")
    parser.add_argument("--psf-steps", type=int, default=5, help="timed PySocialForce steps at N = 1000")
    parser.add_argument("--repeat", type=int, default=1, help="keep the best of this many runs")
    args = parser.parse_args()

    print(f"numba threads: {numba.get_num_threads()}; cpu count: {os.cpu_count()}; dt {DT} s")
    rows = []
    for case in CASES:
        steps = max(2, int(args.steps * case.steps_factor))
        psf_steps = args.psf_steps if case.agents >= 1000 else steps
        orca = _best(lambda c=case, s=steps: time_behavior("orca", c, s), args.repeat)
        sfm = _best(lambda c=case, s=steps: time_behavior("sfm", c, s), args.repeat)
        rvo2 = _best(lambda c=case, s=steps: time_rvo2(c, s), args.repeat)
        psf = _best(lambda c=case, s=psf_steps: time_pysocialforce(c, s), args.repeat)
        rows.append((case, orca, sfm, rvo2, psf))

    header = ("scene", "agents", "orca solve", "orca step", "sfm solve", "sfm step", "RVO2 do_step",
              "RVO2 total", "PySocialForce")
    for title, cell in (("ms per step", lambda ms, n: _fmt(ms)), ("agent-steps per second", _rate)):
        print(f"\n{title}\n")
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for case, orca, sfm, rvo2, psf in rows:
            n = case.agents
            values = [
                cell(orca and orca[0], n), cell(orca and orca[1], n), cell(sfm and sfm[0], n),
                cell(sfm and sfm[1], n), cell(rvo2 and rvo2[0], n), cell(rvo2 and rvo2[1], n), cell(psf, n),
            ]
            print(f"| {case.label} | {n} | " + " | ".join(values) + " |")

    print("\nratios (higher is better for pedsimkit)")
    for case, orca, sfm, rvo2, psf in rows:
        if orca and rvo2:
            print(f"  {case.label:9s} orca vs RVO2 do_step: solve {rvo2[0] / orca[0]:.2f}x, "
                  f"step {rvo2[0] / orca[1]:.2f}x; vs RVO2 total: solve {rvo2[1] / orca[0]:.2f}x")
        if sfm and psf:
            print(f"  {case.label:9s} sfm vs PySocialForce: solve {psf / sfm[0]:.1f}x, "
                  f"step {psf / sfm[1]:.1f}x")


if __name__ == "__main__":
    main()
