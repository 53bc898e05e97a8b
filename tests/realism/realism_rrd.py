"""Read the line strips of a realism recording back with rerun's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa


def read_line_strips(path: Path) -> dict[str, list[np.ndarray]]:
    """{entity path: [strip (K, 2)]} of the static LineStrips2D in ``path``."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    assert len(reader.recordings()) == 1
    out: dict[str, list[np.ndarray]] = {}
    for chunk in reader.stream().to_chunks():
        batch: pa.RecordBatch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith("LineStrips2D:strips"):
                cells = batch.column(name).to_pylist()
                strips = [np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in cells[-1]]
                out[chunk.entity_path] = strips
    return out
