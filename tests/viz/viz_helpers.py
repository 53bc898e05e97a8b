"""Helpers for the visualisation tests: read recordings back with rerun's own reader."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest

from pedsimkit.core.plugins import get_registry


@dataclass
class Entity:
    """Everything one entity holds in a recording: its temporal rows (sorted by step) and static values."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    static: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> list[Any]:
        return [row[name] for row in self.rows]

    @property
    def steps(self) -> list[int]:
        return [row["step"] for row in self.rows]


def read_rrd(path: Path) -> dict[str, Entity]:
    """{entity path: Entity} of the single recording in ``path`` (rerun.chunk.RrdReader)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    assert len(reader.recordings()) == 1
    out: dict[str, Entity] = defaultdict(Entity)
    for chunk in reader.stream().to_chunks():
        batch: pa.RecordBatch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        columns = {}
        for n in names:
            col = batch.column(n)
            columns[n] = col.cast(pa.int64()).to_pylist() if pa.types.is_duration(col.type) else col.to_pylist()
        entity = out[chunk.entity_path]
        for i in range(chunk.num_rows):
            row = {n: columns[n][i] for n in names}
            if chunk.is_static:
                entity.static.update({k: v for k, v in row.items() if v is not None})
            else:
                entity.rows.append(row)
    for entity in out.values():
        entity.rows.sort(key=lambda r: r.get("step", r.get("iteration", 0)))
    return dict(out)


def registered_strategies(*wanted: str) -> list[str]:
    """The strategies among ``wanted`` that are registered (at least one, or the test skips)."""
    names = [n for n in wanted if n in get_registry().names("behavior")]
    if not names:
        pytest.skip(f"none of the strategies {wanted} is registered")
    return names


def xy(points: list[list[float]]) -> np.ndarray:
    """(n, 3) points from a recording -> (n, 2) x, y."""
    return np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, :2]
