"""The compact pedestrian table of a scenario file: one row per pedestrian, CSV or NPZ.

A scenario file may name a table instead of listing its pedestrians (``pedestrians: crowd.csv``,
relative to the scenario file); it reads in a fraction of the time of the same crowd in YAML.
The columns are the YAML fields, pairs split in two (docs/scenario-format.md):

=================  ========  =========================================================
column             default   meaning
=================  ========  =========================================================
``position_x/_y``  required  m
``goal_x/_y``      required  m
``behavior``       orca      a registered strategy
``radius``         0.3       m, > 0
``max_speed``      0.5       m/s, > 0
``velocity_x/_y``  0         m/s
``on_goal``        stop      stop, return or new_goal
``appear_time``    0         s, >= 0
``leave_time``     inf       s, > 0
=================  ========  =========================================================

An empty CSV cell takes the default. An NPZ file holds one 1-D array per column (strings for
``behavior`` and ``on_goal``). Errors name the file, the row as ``pedestrians[i]`` and the field,
in the words of the YAML schema's errors.
"""

from __future__ import annotations

import csv
import io
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.scene import DEFAULT_PEDESTRIAN_MAX_SPEED, DEFAULT_PEDESTRIAN_RADIUS, PedestrianSpec
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ScenarioError

__all__ = ["COLUMNS", "read_pedestrian_table", "write_pedestrian_table"]

_NUMBERS: dict[str, float | None] = {
    "position_x": None,
    "position_y": None,
    "goal_x": None,
    "goal_y": None,
    "radius": DEFAULT_PEDESTRIAN_RADIUS,
    "max_speed": DEFAULT_PEDESTRIAN_MAX_SPEED,
    "velocity_x": 0.0,
    "velocity_y": 0.0,
    "appear_time": 0.0,
    "leave_time": float("inf"),
}
"""Numeric columns and their defaults (None: required)."""
_TEXT = {"behavior": "orca", "on_goal": "stop"}
COLUMNS = (*_NUMBERS, *_TEXT)
"""Every column a table may have."""
_BOUNDS = {"radius": ("gt", 0.0), "max_speed": ("gt", 0.0), "appear_time": ("ge", 0.0), "leave_time": ("gt", 0.0)}
_GOAL_MODES = {"stop": GoalMode.STOP, "return": GoalMode.RETURN, "new_goal": GoalMode.NEW_GOAL}


def read_pedestrian_table(path: Path, shown: str | None = None) -> list[PedestrianSpec]:
    """Read and check a pedestrian table (``.csv`` or ``.npz``); ``shown`` names it in errors.

    Raises:
        ScenarioError: ``"<file>: pedestrians[i].<field>: <problem>"``, or a missing/unknown column.
    """
    name = shown or str(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ScenarioError(f"{name}: a pedestrian table is a .csv or .npz file, got {path.suffix or 'no suffix'!r}")
    try:
        columns, first_line = _read_npz(path, name) if suffix == ".npz" else _read_csv(path, name)
    except OSError as exc:
        raise ScenarioError(f"{name}: cannot read pedestrian table: {exc.strerror or exc}") from None
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise ScenarioError(
            f"{name}: column {unknown[0]!r}: Extra inputs are not permitted (columns: {', '.join(COLUMNS)})"
        )
    missing = [c for c, default in _NUMBERS.items() if default is None and c not in columns]
    if missing:
        raise ScenarioError(f"{name}: column {missing[0]!r}: Field required")
    rows = len(next(iter(columns.values()))) if columns else 0

    def where(i: int, column: str) -> str:
        line = f" (line {first_line + i})" if first_line else ""
        return f"{name}{line}: pedestrians[{i}].{column}"

    numbers = {c: _numeric_column(columns.get(c), rows, default, c, where) for c, default in _NUMBERS.items()}
    for column, (kind, bound) in _BOUNDS.items():
        values = numbers[column]
        ok = values > bound if kind == "gt" else values >= bound
        if not np.all(ok):
            i = int(np.flatnonzero(~ok)[0])
            words = "greater than" if kind == "gt" else "greater than or equal to"
            raise ScenarioError(f"{where(i, column)}: Input should be {words} {bound:g} (got {float(values[i])!r})")
    behavior = _text_column(columns.get("behavior"), rows, _TEXT["behavior"])
    on_goal = _text_column(columns.get("on_goal"), rows, _TEXT["on_goal"])
    bad = np.flatnonzero(~np.isin(on_goal, list(_GOAL_MODES)))
    if len(bad):
        i = int(bad[0])
        raise ScenarioError(
            f"{where(i, 'on_goal')}: Input should be 'stop', 'return' or 'new_goal' (got {str(on_goal[i])!r})"
        )
    n = numbers
    modes = [_GOAL_MODES[m] for m in on_goal.tolist()]
    return [
        PedestrianSpec((px, py), (gx, gy), b, r, s, (vx, vy), m, a, lt)
        for px, py, gx, gy, b, r, s, vx, vy, m, a, lt in zip(
            n["position_x"].tolist(),
            n["position_y"].tolist(),
            n["goal_x"].tolist(),
            n["goal_y"].tolist(),
            behavior.tolist(),
            n["radius"].tolist(),
            n["max_speed"].tolist(),
            n["velocity_x"].tolist(),
            n["velocity_y"].tolist(),
            modes,
            n["appear_time"].tolist(),
            n["leave_time"].tolist(),
            strict=True,
        )
    ]


def write_pedestrian_table(path: Path, pedestrians: Sequence[PedestrianSpec]) -> None:
    """Write ``pedestrians`` as a table (``.csv`` or ``.npz`` by suffix) that reads back equal."""
    columns: dict[str, NDArray[np.generic]] = {
        "position_x": np.array([p.position[0] for p in pedestrians], np.float64),
        "position_y": np.array([p.position[1] for p in pedestrians], np.float64),
        "goal_x": np.array([p.goal[0] for p in pedestrians], np.float64),
        "goal_y": np.array([p.goal[1] for p in pedestrians], np.float64),
        "behavior": np.array([p.behavior for p in pedestrians], dtype=str),
        "radius": np.array([p.radius for p in pedestrians], np.float64),
        "max_speed": np.array([p.max_speed for p in pedestrians], np.float64),
        "velocity_x": np.array([p.velocity[0] for p in pedestrians], np.float64),
        "velocity_y": np.array([p.velocity[1] for p in pedestrians], np.float64),
        "on_goal": np.array([GoalMode(p.on_goal).name.lower() for p in pedestrians], dtype=str),
        "appear_time": np.array([p.appear_time for p in pedestrians], np.float64),
        "leave_time": np.array([p.leave_time for p in pedestrians], np.float64),
    }
    path = Path(path)
    if path.suffix.lower() == ".npz":
        np.savez(path, **columns)  # type: ignore[arg-type]  # numpy's stub types **kwds as the allow_pickle bool
        return
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        # repr() of a float reads back to the same float.
        texts = [c.tolist() if c.dtype.kind == "U" else [repr(v) for v in c.tolist()] for c in columns.values()]
        writer.writerows(zip(*texts, strict=True))


def _read_csv(path: Path, name: str) -> tuple[dict[str, list[str]], int]:
    text = path.read_text(encoding="utf-8")
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if not header:
        raise ScenarioError(f"{name}: empty pedestrian table (need a header line: {', '.join(COLUMNS)})")
    header = [h.strip() for h in header]
    duplicated = {h for h in header if header.count(h) > 1}
    if duplicated:
        raise ScenarioError(f"{name}: column {sorted(duplicated)[0]!r} appears twice")
    body = [row for row in reader if row]
    for k, row in enumerate(body):
        if len(row) != len(header):
            raise ScenarioError(f"{name}: pedestrians[{k}]: {len(row)} values for {len(header)} columns")
    if body:
        cells = list(zip(*body, strict=True))
        return {h: [c.strip() for c in cells[k]] for k, h in enumerate(header)}, 2
    return {h: [] for h in header}, 2


def _read_npz(path: Path, name: str) -> tuple[dict[str, list[str] | NDArray[np.generic]], int]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            columns: dict[str, list[str] | NDArray[np.generic]] = {key: archive[key] for key in archive.files}
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ScenarioError(f"{name}: not a readable .npz pedestrian table ({exc})") from None
    lengths = {key: np.shape(v) for key, v in columns.items()}
    for key, shape in lengths.items():
        if len(shape) != 1:
            raise ScenarioError(f"{name}: column {key!r}: a column is a 1-D array, got shape {shape}")
    if len({s[0] for s in lengths.values()}) > 1:
        raise ScenarioError(
            f"{name}: columns of different lengths: {', '.join(f'{k} {s[0]}' for k, s in lengths.items())}"
        )
    return columns, 0


def _numeric_column(
    values: list[str] | NDArray[np.generic] | None,
    rows: int,
    default: float | None,
    column: str,
    where: Callable[[int, str], str],
) -> NDArray[np.float64]:
    if values is None:
        assert default is not None
        return np.full(rows, default)
    if isinstance(values, np.ndarray) and values.dtype.kind in "fiub":
        return values.astype(np.float64)
    texts = [str(v) for v in (values.tolist() if isinstance(values, np.ndarray) else values)]
    if default is not None:
        texts = [t if t else repr(default) for t in texts]
    try:
        return np.array(texts, dtype=np.float64)
    except ValueError:
        for i, t in enumerate(texts):
            try:
                float(t)
            except ValueError:
                label = where(i, column)
                got = t if t else "an empty cell"
                raise ScenarioError(
                    f"{label}: Input should be a valid number, unable to parse string as a number (got {got!r})"
                ) from None
        raise


def _text_column(values: list[str] | NDArray[np.generic] | None, rows: int, default: str) -> NDArray[np.str_]:
    if values is None:
        return np.full(rows, default)
    texts = np.array([str(v) for v in (values.tolist() if isinstance(values, np.ndarray) else values)], dtype=str)
    result: NDArray[np.str_] = np.where(texts == "", default, texts).reshape(rows)
    return result
