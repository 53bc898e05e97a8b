"""Large crowds: load time, step time and peak memory of ``orca`` and ``sfm`` at 1k, 10k and 100k
pedestrians, with the log-log slope of step time against N, beside RVO2 (pyrvo) and PySocialForce.

Scenes (bench_behaviors.py's): N pedestrians on a jittered 1.5 m grid crossing to the point
reflection of their start; radius 0.3 m, max speed 1.0 m/s, dt 0.1 s, ORCA 10 m / 10 / 5 s / 5 s.
Cases: one scene of 1,000, 10,000 and 100,000, and 100 environments of 1,000 (100k in a batch).

Columns, each case and strategy in a fresh process (so that ``peak MB``, the process's maximum
resident memory, belongs to it alone):

- ``peak MB``: the case's peak resident memory (``VmHWM``), the interpreter and libraries included;
- ``load s``: reading the scenario file (a YAML file naming a CSV pedestrian table) and building
  the world, numba's compiled code already cached on disk;
- ``YAML-list load s``: the same scene written as a YAML list of pedestrians (single scenes up to
  10,000 only), read and built the same way; ``YAML-list load CPU s`` the same in process CPU time;
- ``step ms``: the whole ``World.step`` (strategy + integration + goals + collision events), mean
  over the timed steps after one warm-up step; ``step CPU ms`` the same in process CPU time (all
  threads summed), which a busy machine inflates far less than the wall clock;
- ``slope``: least-squares slope of log(step time) against log(N) over the single scenes;
- RVO2 ``do_step`` (C++ alone) and PySocialForce ``step`` where they finish in the time limit:
  PySocialForce holds N x N arrays, so it runs at 1k only.

Run: ``python benchmarks/bench_scaling.py [--steps 5] [--skip-100k]``. Wall-clock figures, on
whatever else the machine is doing. On a shared machine, compare the ``step CPU ms`` of single cases
on one thread: ``NUMBA_NUM_THREADS=1 python benchmarks/bench_scaling.py --one "1 x 10k" sfm --steps 4``
prints that case's figures as JSON (docs/scenario-format.md, "Large crowds").
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_behaviors import DT, MAX_SPEED, ORCA, RADIUS, Case, layouts, time_pysocialforce, time_rvo2

from pedsimkit.core.pedestrian_table import write_pedestrian_table
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scene import PedestrianSpec, Scene
from pedsimkit.core.world import World, WorldConfig

CASES = {
    "1 x 1k": Case("1 x 1k", 1, 1_000),
    "1 x 10k": Case("1 x 10k", 1, 10_000),
    "1 x 100k": Case("1 x 100k", 1, 100_000),
    "100 x 1k": Case("100 x 1k", 100, 1_000),
}


def _write_scenarios(case: Case, behavior: str, folder: Path, as_list: bool = False) -> list[Path]:
    """One scenario file (YAML naming a CSV table, or listing the pedestrians) per environment of ``case``."""
    paths = []
    for e, (starts, goals) in enumerate(layouts(case)):
        peds = [
            PedestrianSpec(tuple(map(float, s)), tuple(map(float, g)), behavior, RADIUS, MAX_SPEED)
            for s, g in zip(starts, goals, strict=True)
        ]
        path = folder / f"scene{e}.yaml"
        if as_list:
            listed = [
                {"position": list(p.position), "goal": list(p.goal), "behavior": behavior, "radius": RADIUS}
                for p in peds
            ]
            path.write_text(yaml.safe_dump({"dt": DT, "pedestrians": listed, "behaviors": {"orca": ORCA}}))
        else:
            write_pedestrian_table(folder / f"crowd{e}.csv", peds)
            path.write_text(yaml.safe_dump({"dt": DT, "pedestrians": f"crowd{e}.csv", "behaviors": {"orca": ORCA}}))
        paths.append(path)
    return paths


def run_one(label: str, behavior: str, steps: int) -> dict[str, float]:
    """Load, build and step one case in this process; returns the figures."""
    case = CASES[label]
    with tempfile.TemporaryDirectory() as tmp:
        paths = _write_scenarios(case, behavior, Path(tmp))
        # Compile (or load from numba's cache) on a small scene first: load time is not JIT time.
        warm = Path(tmp) / "warm"
        warm.mkdir()
        tiny, _ = load_scenario_file(_write_scenarios(Case("tiny", 1, 4), behavior, warm)[0])
        World([tiny], WorldConfig(dt=DT)).step()
        start = time.perf_counter()
        scenes: list[Scene] = [load_scenario_file(p)[0] for p in paths]
        world = World(scenes, WorldConfig(dt=DT), seed=0)
        load = time.perf_counter() - start
        yaml_load = yaml_load_cpu = math.nan
        if case.envs == 1 and case.agents <= 10_000:
            listed = Path(tmp) / "listed"
            listed.mkdir()
            (path,) = _write_scenarios(case, behavior, listed, as_list=True)
            start, cpu = time.perf_counter(), time.process_time()
            World([load_scenario_file(path)[0]], WorldConfig(dt=DT), seed=0)
            yaml_load, yaml_load_cpu = time.perf_counter() - start, time.process_time() - cpu
    world.step()
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        world.step()
    step_ms = 1e3 * (time.perf_counter() - start) / steps
    step_cpu_ms = 1e3 * (time.process_time() - cpu) / steps
    return {
        "load_s": load,
        "yaml_load_s": yaml_load,
        "yaml_load_cpu_s": yaml_load_cpu,
        "step_ms": step_ms,
        "step_cpu_ms": step_cpu_ms,
        "peak_mb": _peak_mb(),
    }


def _peak_mb() -> float:
    """This process's peak resident memory, MB: VmHWM, which (unlike ru_maxrss) starts afresh at
    exec instead of keeping the forking parent's peak."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child(label: str, behavior: str, steps: int, timeout: float) -> dict[str, float] | None:
    command = [sys.executable, __file__, "--one", label, behavior, "--steps", str(steps)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=True)
    except (subprocess.TimeoutExpired, subprocess.CalledProcessError) as exc:
        print(f"  {label} {behavior}: did not finish ({type(exc).__name__})", file=sys.stderr)
        return None
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def _slope(points: list[tuple[int, float]]) -> float:
    if len(points) < 2:
        return math.nan
    x, y = np.log([p[0] for p in points]), np.log([p[1] for p in points])
    return float(np.polyfit(x, y, 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5, help="timed steps per case (fewer at 100k)")
    parser.add_argument("--skip-100k", action="store_true", help="only the 1k and 10k cases")
    parser.add_argument("--timeout", type=float, default=300.0, help="s per case and strategy")
    parser.add_argument("--one", nargs=2, metavar=("CASE", "BEHAVIOR"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one[0], args.one[1], args.steps)))
        return
    labels = [k for k in CASES if not (args.skip_100k and "100" in k)]
    rows = []
    slopes: dict[str, list[tuple[int, float]]] = {"orca": [], "sfm": []}
    for label in labels:
        case = CASES[label]
        steps = max(1, args.steps if case.agents <= 10_000 else args.steps // 2)
        figures = {b: _child(label, b, steps, args.timeout) for b in ("orca", "sfm")}
        for b, f in figures.items():
            if f is not None and case.envs == 1:
                slopes[b].append((case.agents, f["step_ms"]))
        rvo = time_rvo2(case, steps) if case.agents <= 10_000 else None
        psf = time_pysocialforce(case, steps) if case.agents <= 1_000 else None
        rows.append((label, figures, rvo, psf))
    columns = ["case", "strategy", "load s", "YAML-list load s", "YAML-list load CPU s", "step ms", "step CPU ms"]
    columns += ["peak MB", "RVO2 do_step ms", "PySocialForce step ms"]
    print("| " + " | ".join(columns) + " |")
    print("|---|---|" + "---:|" * (len(columns) - 2))
    for label, figures, rvo, psf in rows:
        for b, f in figures.items():
            ref = (f"{rvo[0]:.1f}" if rvo else "-") if b == "orca" else (f"{psf:.1f}" if psf else "-")
            ref_cols = f"{ref} | -" if b == "orca" else f"- | {ref}"
            if f is None:
                print(f"| {label} | {b} | did not finish | | | | | | {ref_cols} |")
            else:
                listed = "-" if math.isnan(f["yaml_load_s"]) else f"{f['yaml_load_s']:.2f}"
                listed += " | -" if math.isnan(f["yaml_load_cpu_s"]) else f" | {f['yaml_load_cpu_s']:.2f}"
                figures_cols = (
                    f"{f['load_s']:.2f} | {listed} | {f['step_ms']:.1f} | {f['step_cpu_ms']:.1f} | {f['peak_mb']:.0f}"
                )
                print(f"| {label} | {b} | {figures_cols} | {ref_cols} |")
    print()
    print(
        "log-log slope of step time over the single scenes: "
        + ", ".join(f"{b} {_slope(p):.2f}" for b, p in slopes.items())
    )


if __name__ == "__main__":
    main()
