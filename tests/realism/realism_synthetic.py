"""Tiny synthetic ETH-style recordings (``obsmat.txt``) written in a test's tmp_path."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAMES_PER_ANNOTATION = 10  # as in UCY: 25 frame numbers per second, annotated at 2.5 Hz
ANNOTATION_DT = 0.4


@dataclass(frozen=True)
class Walker:
    """A pedestrian walking a straight line at constant velocity.

    Attributes:
        track_id: its id in the file.
        start_annotation: index of its first annotation.
        start: (x, y) m.
        velocity: (vx, vy) m/s.
        annotations: number of annotations (its duration is ``(annotations - 1) * 0.4`` s).
    """

    track_id: int
    start_annotation: int
    start: tuple[float, float]
    velocity: tuple[float, float]
    annotations: int

    def positions(self) -> np.ndarray:
        """(A, 2) m at its annotation times."""
        t = np.arange(self.annotations) * ANNOTATION_DT
        return np.asarray(self.start) + t[:, None] * np.asarray(self.velocity)


def write_obsmat(path: Path, walkers: Sequence[Walker]) -> Path:
    """Write ``walkers`` as an 8-column obsmat file (frame id x z y vx vz vy); returns ``path``."""
    rows = []
    for w in walkers:
        for i, (x, y) in enumerate(w.positions()):
            frame = (w.start_annotation + i) * FRAMES_PER_ANNOTATION
            rows.append((frame, w.track_id, x, 0.0, y, w.velocity[0], 0.0, w.velocity[1]))
    rows.sort()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(" ".join(f"{v:.6f}" for v in r) + "\n" for r in rows), encoding="utf-8")
    return path


SEPARATED = [
    Walker(1, 0, (0.0, 0.0), (1.2, 0.0), 21),  # 8 s along +x
    Walker(2, 5, (30.0, 0.0), (0.0, 1.0), 21),  # far away, along +y, from 2 s
    Walker(3, 0, (-30.0, 20.0), (0.05, 0.0), 21),  # stands about: not scored (< 1 m)
]
"""Walkers that never come near each other: each walks alone."""

HEAD_ON = [
    Walker(1, 0, (0.0, 0.0), (1.0, 0.0), 21),
    Walker(2, 0, (8.0, 0.0), (-1.0, 0.0), 21),
]
"""Two walkers on one line towards each other (they pass through each other in the recording)."""
