"""How much rerun recording slows a simulation down.

Steps per second of

- a bare world (``World.step`` + the ``straight`` robot policy, as ``pedsimkit simulate`` runs it):
  no recorder calls at all, recording off (a :class:`~pedsimkit.viz.NullRecorder` called every
  step), and on (the default :class:`~pedsimkit.viz.RecorderConfig`: every layer);
- the batched navigation env (``CrowdNavVecEnv.step`` with the paper's sensors, 4 environments,
  environment 0 recorded): no recorder calls, recording on without the maps (``maps=False``),
  and on with the maps as images.

Every variant runs ``--repeats`` times, interleaved, and the best run counts (the machine is
shared; the best run is the least disturbed one). The slowdown is against "no calls". Recordings
go to a temporary directory; the table gives their size. Run:
``python benchmarks/bench_recording.py [--steps 300] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.world import World
from pedsimkit.viz import BaseRecorder, NullRecorder, Recorder, RecorderConfig

Run = Callable[[BaseRecorder | None, int], float]
"""(recorder, or None for a loop without recorder calls; steps) -> seconds per step."""


def world_run(scenario: str, behavior: str | dict[str, float], pedestrians: int | None) -> Run:
    """Steps of a one-environment world driven by the ``straight`` policy."""
    policy = get_registry().policy("straight")
    params = (
        {}
        if pedestrians is None
        else {"pedestrians": pedestrians, "room_size": 14.0, "circle_radius": (4.0, 5.0)}
    )

    def run(rec: BaseRecorder | None, steps: int) -> float:
        world = World([make_scene(scenario, np.random.default_rng(0), behavior, params)], seed=0)
        for _ in range(3):  # numba kernels compiled, caches warm
            world.step(policy.act({}, world.state))
        if rec is None:
            start = time.perf_counter()
            for _ in range(steps):
                world.step(policy.act({}, world.state))
            return (time.perf_counter() - start) / steps
        rec.log_world(world)
        start = time.perf_counter()
        for _ in range(steps):
            events = world.step(policy.act({}, world.state))
            rec.log_world(world, events)
        rec.close()
        return (time.perf_counter() - start) / steps

    return run


def env_run(num_envs: int) -> Run:
    """Steps of the paper's env batch with random discrete actions."""
    from pedsimkit.envs import CrowdNavVecEnv, EnvConfig, EnvGroup

    groups = [EnvGroup(scenario="random", behavior="orca", count=num_envs)]

    def run(rec: BaseRecorder | None, steps: int) -> float:
        env = CrowdNavVecEnv(EnvConfig(groups=groups, seed=0))
        rng = np.random.default_rng(0)
        obs = env.reset()
        for _ in range(3):
            obs, *_ = env.step(rng.integers(0, 28, env.num_agents))
        if rec is not None:
            rec.log_env_step(env, obs)
        start = time.perf_counter()
        for _ in range(steps):
            actions = rng.integers(0, 28, env.num_agents)
            obs, reward, _, _, info = env.step(actions)
            if rec is not None:
                rec.log_env_step(env, obs, reward, info, actions=actions)
        if rec is not None:
            rec.close()
        return (time.perf_counter() - start) / steps

    return run


def measure(
    run: Run, makers: dict[str, Callable[[], BaseRecorder | None]], steps: int, repeats: int
) -> dict[str, tuple[float, int]]:
    """Best seconds per step and recording size (bytes) of each variant."""
    best = dict.fromkeys(makers, float("inf"))
    size = dict.fromkeys(makers, 0)
    for _ in range(repeats):
        for name, make in makers.items():
            rec = make()
            best[name] = min(best[name], run(rec, steps))
            path = getattr(rec, "path", None)
            size[name] = path.stat().st_size if path is not None else 0
    return {name: (best[name], size[name]) for name in makers}


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_rec_"))
    rows: list[tuple[str, str, float, float, int]] = []

    def recorder(name: str, **cfg: bool) -> Callable[[], BaseRecorder]:
        return lambda: Recorder(tmp / f"{name}.rrd", RecorderConfig(**cfg), recording_id="bench")

    def none() -> None:
        return None

    cases: list[tuple[str, Run, dict[str, Callable[[], BaseRecorder | None]]]] = [
        (
            "world random orca+sfm (4 peds, 2 robots)",
            world_run("random", {"orca": 0.5, "sfm": 0.5}, None),
            {"no calls": none, "off": NullRecorder, "on": recorder("w1")},
        ),
        (
            "world circular orca (20 peds, 1 robot)",
            world_run("circular", "orca", 20),
            {"no calls": none, "off": NullRecorder, "on": recorder("w2")},
        ),
    ]
    try:
        cases.append(
            (
                "env random orca x4 (maps), env 0 recorded",
                env_run(4),
                {"no calls": none, "on, no maps": recorder("e1", maps=False), "on, maps": recorder("e2")},
            )
        )
    except ImportError as exc:
        print(f"env cases skipped: {exc}")
    for label, run, makers in cases:
        res = measure(run, makers, args.steps, args.repeats)
        base = res["no calls"][0]
        for name, (sec, size) in res.items():
            rows.append((label, name, 1.0 / sec, sec / base, size))
    width = max(len(r[0]) for r in rows)
    print(f"{'case':<{width}}  {'recording':<12} {'steps/s':>9} {'slowdown':>9} {'file':>9}")
    for case, name, sps, slow, size in rows:
        print(f"{case:<{width}}  {name:<12} {sps:>9.0f} {slow:>8.2f}x {size / 1024:>7.0f}KB")


if __name__ == "__main__":
    main()
