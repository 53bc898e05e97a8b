"""``simulate --out`` at scale: the fast CSV is Python's formatting byte for byte; NPZ and Parquet
hold the same table."""

from __future__ import annotations

import io

import numpy as np
import pytest

from pedsimkit.io.trajectory_files import _python_csv_body, _write_csv, trajectory_columns

SCENE = """\
dt: 0.1
pedestrians:
  - {position: [-4.0, 0.0], goal: [4.0, 0.0], behavior: orca}
  - {position: [4.0, 0.5], goal: [-4.0, 0.5], behavior: sfm}
robots:
  - {position: [0.0, -4.0], goal: [0.0, 4.0], heading: 1.5708}
"""


def _fast_csv(rows: np.ndarray, dt: float, peds: int) -> str:
    handle = io.BytesIO()
    _write_csv(handle, rows, dt, peds)
    return handle.getvalue().decode()


def test_fast_csv_equals_python_formatting_on_hard_numbers() -> None:
    rng = np.random.default_rng(0)
    values = np.concatenate(
        [
            rng.normal(0, 10, 40_000),
            rng.uniform(-1e6, 1e6, 20_000),
            np.round(rng.uniform(-50, 50, 20_000), 6),  # on the grid: formatting must not drift
            (np.arange(-2000, 2000) + 0.5) / 1e6,  # decimal ties (not exact in binary)
            np.arange(-64, 64) / 128.0,  # exact binary ties at the 6th decimal: half to even
            [0.0, -0.0, 1e-9, -1e-9, 4.9999995e-7, -4.9999995e-7, 999999.9999995, 1e-300],
        ]
    )
    values = values[: len(values) // 12 * 12]
    rows = values.reshape(-1, 3, 4)  # 3 agents: 2 pedestrians, 1 robot
    for dt in (0.1, 0.05, 1 / 30):
        header = "step,time,id,kind,x,y,vx,vy\n"
        assert _fast_csv(rows, dt, 2) == header + _python_csv_body(rows, dt, 2)


def test_non_finite_values_fall_back_to_python_formatting() -> None:
    rows = np.zeros((2, 2, 4))
    rows[1, 0, 2] = np.nan
    assert "nan" in _fast_csv(rows, 0.1, 1)


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_columnar_outputs_hold_the_csv_table(tmp_path, cli, suffix: str) -> None:
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE)
    outs = {}
    for ext in (".csv", suffix):
        out = tmp_path / f"traj{ext}"
        result = cli("simulate", str(scene), "--steps", "20", "--out", str(out))
        assert result.returncode == 0, result.stderr
        outs[ext] = out
    text = np.genfromtxt(outs[".csv"], delimiter=",", names=True, dtype=None, encoding="utf-8")
    if suffix == ".npz":
        with np.load(outs[suffix]) as archive:
            columns = {k: archive[k] for k in archive.files}
    else:
        import pyarrow.parquet as pq

        columns = {k: np.asarray(v) for k, v in pq.read_table(outs[suffix]).to_pydict().items()}
    assert len(columns["x"]) == len(text) == 21 * 3
    assert np.array_equal(columns["step"], text["step"]) and np.array_equal(columns["id"], text["id"])
    assert list(columns["kind"]) == list(text["kind"])
    for name in ("time", "x", "y", "vx", "vy"):
        np.testing.assert_allclose(columns[name], text[name], atol=5e-7)


def test_trajectory_columns_shapes() -> None:
    rows = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4)
    columns = trajectory_columns(rows, 0.5, 2)
    assert columns["step"].tolist() == [0, 0, 0, 1, 1, 1] and columns["id"].tolist() == [0, 1, 2, 0, 1, 2]
    assert columns["kind"].tolist() == ["pedestrian", "pedestrian", "robot"] * 2
    assert columns["time"].tolist() == [0, 0, 0, 0.5, 0.5, 0.5] and columns["vy"][-1] == 23.0
