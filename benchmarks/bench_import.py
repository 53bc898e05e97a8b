"""Throughput of ``pedsimkit import-bag`` on a generated SPENCER recording.

The recording (written in a temporary directory): ``--minutes`` (default 10) of a robot driving
circles (``/tf`` odom -> base_footprint at 15 Hz, a latched ``/tf_static`` laser mount), 20 tracks
at 15 Hz on ``/spencer/perception/tracked_persons`` (SPENCER TrackedPersons, exact definition), a
720-beam front laser at 15 Hz on ``/spencer/sensors/laser_front/echo0`` and ``/cmd_vel`` at 15 Hz.

Columns:

- ``read s``: open the bag and decode every selected message (rosbags), no processing;
- ``import s``: the whole :func:`pedsimkit.io.import_bag` (read, tf tree, tracks, both maps);
- ``frames/s`` and ``messages/s``: dataset frames and bag messages per second of ``import s``;
- ``save s``: writing the ``.npz`` (atomic).

Run: ``python benchmarks/bench_import.py [--minutes 10] [--formats ros1,mcap,sqlite3] [--rate 10]``.
Wall-clock timings on whatever else the machine runs; rerun for noise.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pedsimkit.io import Bag, ImportOptions, SpencerBagWriter, import_bag

RATE_HZ = 15.0
TRACKS = 20
BEAMS = 720
SUFFIX = {"ros1": ".bag", "mcap": ".mcap", "sqlite3": ".db3"}


def generate(path: Path, fmt: str, minutes: float, seed: int = 0) -> int:
    """Write the recording; returns the number of messages."""
    rng = np.random.default_rng(seed)
    steps = int(minutes * 60 * RATE_HZ)
    start = rng.uniform(-4.0, 4.0, (TRACKS, 2))
    vel = rng.uniform(-0.8, 0.8, (TRACKS, 2))
    angles = np.linspace(-np.pi / 2, np.pi / 2, BEAMS)
    t0 = 1_400_000_000 * 10**9
    with SpencerBagWriter(path, fmt) as w:
        w.transform(t0, "base_footprint", "laser_front_link", (0.3, 0.0, 0.25), 0.0, static=True)
        for k in range(steps):
            t = k / RATE_HZ
            stamp = t0 + round(t * 1e9)
            yaw = 0.1 * t
            robot = np.array([5.0 * np.sin(yaw), 5.0 * (1.0 - np.cos(yaw))])
            w.transform(stamp, "odom", "base_footprint", robot, yaw)
            # Pedestrians bounce inside a 16 m box around the origin.
            pos = (start + vel * t + 8.0) % 32.0
            pos = np.where(pos > 16.0, 32.0 - pos, pos) - 8.0
            w.tracked_persons(stamp + 20_000_000, np.arange(TRACKS), pos, vel)
            ranges = 2.0 + 1.5 * np.abs(np.sin(3.0 * angles + 0.2 * t)) + rng.normal(0.0, 0.01, BEAMS)
            ranges[rng.random(BEAMS) < 0.1] = np.inf
            w.laser_scan("/spencer/sensors/laser_front/echo0", stamp, "laser_front_link", ranges,
                         angle_min=-np.pi / 2, angle_increment=np.pi / (BEAMS - 1))  # fmt: skip
            w.twist("/cmd_vel", stamp, 0.5, 0.1)
        return sum(w.counts.values())


def read_only(path: Path) -> tuple[float, int]:
    """Seconds to decode every message of the topics an import reads, and their count."""
    began = time.perf_counter()
    with Bag([path]) as bag:
        count = sum(1 for _ in bag.messages(list(bag.topics)))
    return time.perf_counter() - began, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the generated recording")
    parser.add_argument("--formats", default="ros1,mcap,sqlite3", help="storages to measure")
    parser.add_argument(
        "--rate", type=float, default=10.0, help="dataset frames per second (0: per track message)"
    )
    args = parser.parse_args()
    header = (
        f"{'storage':<8} {'size MB':>8} {'messages':>9} {'write s':>8} {'read s':>7} {'import s':>9} "
        f"{'frames':>7} {'frames/s':>9} {'messages/s':>11} {'save s':>7}"
    )
    print(f"{args.minutes:g} min SPENCER recording: {TRACKS} tracks + {BEAMS}-beam laser + tf + cmd_vel at "
          f"{RATE_HZ:g} Hz; dataset at {args.rate:g} Hz")  # fmt: skip
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        warm = Path(tmp) / "warm.bag"  # numba compiles the rasterisers on first use: keep that out
        generate(warm, "ros1", 0.05)
        import_bag([warm])
        for fmt in args.formats.split(","):
            path = Path(tmp) / f"rec{SUFFIX[fmt]}"
            began = time.perf_counter()
            messages = generate(path, fmt, args.minutes)
            write_s = time.perf_counter() - began
            size = sum(p.stat().st_size for p in ([path] if path.is_file() else path.rglob("*")))
            read_s, _ = read_only(path)
            began = time.perf_counter()
            result = import_bag([path], ImportOptions(rate_hz=args.rate))
            import_s = time.perf_counter() - began
            began = time.perf_counter()
            result.dataset.save(Path(tmp) / f"{fmt}.npz")
            save_s = time.perf_counter() - began
            frames = len(result.dataset)
            print(
                f"{fmt:<8} {size / 1e6:>8.1f} {messages:>9d} {write_s:>8.1f} {read_s:>7.1f} {import_s:>9.1f} "
                f"{frames:>7d} {frames / import_s:>9.0f} {result.messages / import_s:>11.0f} {save_s:>7.1f}"
            )


if __name__ == "__main__":
    main()
