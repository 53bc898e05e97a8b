"""Per-frame rows of many entities, buffered and sent to rerun as a few columnar chunks.

One ``RecordingStream.log`` call costs 40-300 µs (docs/visualisation.md), more than a whole world
step of a small scene. The recorder therefore appends each frame's arrays to these buffers (a few
µs) and sends every entity's buffered frames with one ``send_columns`` call every ``flush_every``
frames, which costs about 5 µs per frame and entity.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import rerun as rr
from numpy.typing import NDArray

__all__ = ["ColumnStore"]

_Kind = Literal["instances", "strips", "rows", "bar"]
Transform = Callable[[dict[str, NDArray[Any]], NDArray[np.int64]], tuple[dict[str, NDArray[Any]], NDArray[np.int64]]]


@dataclass
class _Entity:
    """The buffered frames of one entity."""

    kind: _Kind
    archetype: Any
    keys: tuple[str, ...] = ()
    frames: list[int] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    rows: list[tuple[NDArray[Any], ...]] = field(default_factory=list)
    strip_points: list[NDArray[np.float32]] = field(default_factory=list)
    strip_lengths: list[NDArray[np.int64]] = field(default_factory=list)
    nbytes: int = 0

    def append(self, path: str, frame: int, components: dict[str, NDArray[Any]]) -> None:
        keys = tuple(components)
        if not self.keys:
            self.keys = keys
        elif keys != self.keys:
            raise ValueError(f"{path}: components {sorted(keys)} differ from earlier rows {sorted(self.keys)}")
        self.frames.append(frame)
        values = tuple(components.values())
        self.rows.append(values)
        self.nbytes += sum(v.nbytes for v in values)

    def clear(self) -> None:
        self.nbytes = 0
        self.frames.clear()
        self.lengths.clear()
        self.rows.clear()
        self.strip_points.clear()
        self.strip_lengths.clear()


class ColumnStore:
    """Buffers rows by entity path; :meth:`flush` sends them, one chunk per entity."""

    def __init__(self) -> None:
        self._entities: dict[str, _Entity] = {}
        self._heights: dict[str, dict[str, float]] = {}
        self._transforms: dict[str, Transform] = {}

    def transform(self, path: str, fn: Transform) -> None:
        """Compute ``path``'s components at flush time: ``fn(parts, lengths) -> (parts, lengths)``.

        The rows then hold the inputs (for example pedestrian states) and ``fn`` turns all buffered
        rows into the drawn components at once (for example leg positions), one vectorised call
        per flush instead of one per frame.
        """
        self._transforms[path] = fn

    def lift(self, path: str, **heights: float) -> None:
        """Components of ``path`` that are logged as (n, 2) and sent as (n, 3) at these heights z.

        Adding the z column once per flush instead of once per frame saves an array per row.
        """
        self._heights[path] = heights

    def __len__(self) -> int:
        """Entities with buffered rows."""
        return sum(1 for e in self._entities.values() if e.frames)

    @property
    def nbytes(self) -> int:
        """Bytes of array data buffered (strip points included)."""
        return sum(e.nbytes + sum(p.nbytes for p in e.strip_points) for e in self._entities.values())

    def _entity(self, path: str, kind: _Kind, archetype: Any) -> _Entity:
        entity = self._entities.get(path)
        if entity is None:
            entity = self._entities[path] = _Entity(kind, archetype)
        elif entity.kind != kind or entity.archetype is not archetype:
            raise ValueError(f"{path}: logged as {entity.archetype.__name__} ({entity.kind}) before")
        return entity

    def instances(self, path: str, archetype: Any, frame: int, **components: NDArray[Any]) -> None:
        """One row of ``n`` instances: every component array has ``n`` entries along axis 0 (n may be 0)."""
        values = iter(components.values())
        n = len(next(values))
        if any(len(v) != n for v in values):
            raise ValueError(f"{path}: components have different instance counts")
        entity = self._entity(path, "instances", archetype)
        entity.append(path, frame, components)
        entity.lengths.append(n)

    def strips(
        self,
        path: str,
        archetype: Any,
        frame: int,
        points: NDArray[np.float32],
        lengths: NDArray[np.int64],
        **components: NDArray[Any],
    ) -> None:
        """One row of ``n`` line strips: ``points`` (P, D) of all strips in order, ``lengths`` (n,), sum P.

        Every other component has ``n`` entries (one per strip).
        """
        entity = self._entity(path, "strips", archetype)
        entity.append(path, frame, components)
        entity.strip_points.append(points)
        entity.strip_lengths.append(lengths)
        entity.lengths.append(len(lengths))

    def row(self, path: str, archetype: Any, frame: int, **components: NDArray[Any]) -> None:
        """One row whose components are fixed-size arrays (Scalars (k,), an image buffer (bytes,))."""
        self._entity(path, "rows", archetype).append(path, frame, components)

    def bar(self, path: str, frame: int, values: NDArray[np.float32]) -> None:
        """One bar chart row of K values (K fixed per entity)."""
        self._entity(path, "bar", rr.BarChart).append(path, frame, {"values": values})

    def flush(
        self, stream: rr.RecordingStream, indexes: Callable[[NDArray[np.int64]], Sequence[rr.TimeColumn]]
    ) -> None:
        """Send every entity's buffered rows; ``indexes(frames)`` gives the time columns of those frames."""
        for path, entity in self._entities.items():
            if not entity.frames:
                continue
            frames = np.asarray(entity.frames, dtype=np.int64)
            columns = _columns(entity, self._heights.get(path, {}), self._transforms.get(path))
            stream.send_columns(path, indexes=indexes(frames), columns=columns)
            entity.clear()


def _columns(entity: _Entity, heights: dict[str, float], transform: Transform | None) -> Any:
    """The rerun component columns of an entity's buffered rows (2-D components lifted to ``heights``)."""
    join = np.stack if entity.kind in ("rows", "bar") else np.concatenate
    parts = {key: join([row[i] for row in entity.rows]) for i, key in enumerate(entity.keys)}
    lengths = np.asarray(entity.lengths, dtype=np.int64)
    if transform is not None:
        parts, lengths = transform(parts, lengths)
    for key, z in heights.items():
        flat = parts[key].reshape(-1, 2)
        lifted = np.empty((len(flat), 3), dtype=np.float32)
        lifted[:, :2] = flat
        lifted[:, 2] = z
        parts[key] = lifted
    if entity.kind == "rows":
        return entity.archetype.columns(**parts)
    if entity.kind == "bar":
        descriptor = rr.BarChart(values=np.zeros(1, np.float32)).as_component_batches()[0].component_descriptor()
        return [
            rr.ComponentColumn(
                descriptor, rr.components.TensorDataBatch(_tensor_rows(parts["values"], len(entity.frames)))
            )
        ]
    if entity.kind == "strips":
        parts["strips"] = _strip_array(
            np.concatenate(entity.strip_points), np.concatenate(entity.strip_lengths), entity.archetype
        )
    return entity.archetype.columns(**parts).partition(lengths)


def _strip_array(points: NDArray[np.float32], lengths: NDArray[np.int64], archetype: Any) -> pa.Array:
    """An arrow ``list<fixed_size_list<float32, D>>`` of strips, built without a Python loop per strip."""
    batch_type = rr.components.LineStrip3DBatch if archetype is rr.LineStrips3D else rr.components.LineStrip2DBatch
    list_type = batch_type._ARROW_DATATYPE
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(flat, type=list_type.value_type)
    offsets = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=list_type)


def _tensor_rows(values: NDArray[np.float32], rows: int) -> pa.Array:
    """``rows`` 1-D float32 tensors of K values each, as rerun's TensorData arrow struct.

    rerun's own converter takes one tensor per call (about 120 µs each); this builds the same
    struct (shape, names = null, buffer = dense union holding the F32 list) for all rows at once.
    """
    data = np.ascontiguousarray(values, dtype=np.float32).reshape(rows, -1)
    k = data.shape[1]
    struct_type = rr.components.TensorDataBatch._ARROW_DATATYPE
    shape = pa.ListArray.from_arrays(
        pa.array(np.arange(rows + 1, dtype=np.int32)),
        pa.array(np.full(rows, k, np.uint64)),
        type=struct_type.field("shape").type,
    )
    names = pa.nulls(rows, type=struct_type.field("names").type)
    union_type = struct_type.field("buffer").type
    field_names = [union_type.field(i).name for i in range(union_type.num_fields)]
    children = []
    for i in range(union_type.num_fields):
        child_type = union_type.field(i).type
        if field_names[i] == "F32":
            offsets = pa.array(np.arange(0, rows * k + 1, k, dtype=np.int32))
            children.append(pa.ListArray.from_arrays(offsets, pa.array(data.reshape(-1)), type=child_type))
        else:
            children.append(pa.array([], type=child_type))
    code = union_type.type_codes[field_names.index("F32")]
    type_ids = pa.py_buffer(np.full(rows, code, np.int8).tobytes())
    value_offsets = pa.py_buffer(np.arange(rows, dtype=np.int32).tobytes())
    buffer = pa.Array.from_buffers(union_type, rows, [None, type_ids, value_offsets], children=children)
    return pa.StructArray.from_arrays([shape, names, buffer], fields=list(struct_type))
