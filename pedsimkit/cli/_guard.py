"""The one layer every CLI command runs through: values checked, outputs staged.

:func:`guard_command` wraps a command's callback so that, before the command does any work,

- every float option is finite, every seed in [0, 2**32 - 1], ports in 1..65535, a device one torch
  has, counts that size arrays within the memory budget (:mod:`pedsimkit._limits`), and the bounds
  of :data:`VALUE_BOUNDS` hold;
- every output it names (:data:`OUTPUTS`) is checked (parent exists and is writable, not a
  directory, not a device) and staged: written to a hidden temporary sibling and moved to its final
  name only when the whole command succeeded (:mod:`pedsimkit._atomic`).

A command's own checks (which need the scene or the file) come on top of these.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from pedsimkit._atomic import command_outputs
from pedsimkit._limits import check_device, check_finite, check_memory, check_seed

__all__ = ["OUTPUTS", "VALUE_BOUNDS", "guard_command"]

OutputKind = Literal["file", "directory"]

OUTPUTS: dict[str, dict[str, OutputKind]] = {
    "simulate": {"out": "file", "rrd": "file", "png": "file"},
    "evaluate": {"json_out": "file", "jsonl": "file", "rrd": "file", "png": "file"},
    "export": {"out_dir": "directory"},
    "curves": {"out": "file"},
    "reproduce": {"out": "directory"},
    "demo": {"out": "directory"},
    "realism": {"markdown": "file", "json_out": "file", "png": "file", "rrd": "file"},
    # Not --study: the optuna journal is shared with live workers and written as trials finish.
    "calibrate": {"out": "file", "json_out": "file"},
}
"""Per command, the parameters that name its outputs (import-bag, convert-trajectories and
validate stage their own outputs; train's run directory is resumable by design; calibrate's study
journal is the shared, append-only state of its workers)."""

VALUE_BOUNDS: dict[str, dict[str, tuple[float | None, float | None, bool]]] = {
    # parameter: (low, high, low is open); floats must also be finite, None means no bound
    "simulate": {"dt": (0.0, 10.0, False)},
    "convert-trajectories": {
        # ROS time is an unsigned 32-bit second count.
        "start_stamp": (0.0, 2.0**32 - 1, False),
        "robot_speed": (0.0, 100.0, True),
        "start_time": (0.0, None, False),
        "frame_rate": (0.0, None, True),
        "annotation_rate": (0.0, None, True),
    },
    "import-bag": {"map_size": (1, 1024, False)},
    "view": {"port": (1, 65535, False), "web_port": (1, 65535, False)},
}
"""Per command, ranges of numeric parameters beyond "finite"."""

_EPISODE_RECORD_BYTES = 4096
"""One evaluation episode's record (metrics, path statistics) with the Python object overhead."""
_ENV_BYTES = 4 << 20
"""One batched environment: world state, sensors, 48 x 48 maps and their scratch arrays."""
_EXPORT_SAMPLE_BYTES = 4 * 4 * 48 * 48 * 3
"""One export check observation (4 map channels of 48 x 48 float32) through torch, TorchScript and ONNX."""


def _label(name: str) -> str:
    return "--json" if name == "json_out" else "--" + name.replace("_", "-")


def _check_values(command: str, values: dict[str, Any]) -> None:
    bounds = VALUE_BOUNDS.get(command, {})
    for name, value in values.items():
        if isinstance(value, bool) or value is None:
            continue
        label = _label(name)
        if name == "seed" and isinstance(value, int):
            check_seed(value, label)
        if isinstance(value, float):
            check_finite(value, label)
        if name in bounds and isinstance(value, int | float):
            low, high, low_open = bounds[name]
            check_finite(float(value), label, low=low, high=high, low_open=low_open)
    if command == "train" and values.get("device") is not None:
        check_device(values["device"])
    episodes, batch = values.get("episodes"), values.get("batch")
    if isinstance(episodes, int) and episodes > 0:
        check_memory("--episodes", episodes * _EPISODE_RECORD_BYTES, f"{episodes} episode records")
    if isinstance(batch, int) and batch > 0:
        envs = min(batch, episodes) if isinstance(episodes, int) and episodes > 0 else batch
        check_memory("--batch", envs * _ENV_BYTES, f"{envs} environments")
    samples = values.get("samples")
    if command == "export" and isinstance(samples, int) and samples > 0:
        check_memory("--samples", samples * _EXPORT_SAMPLE_BYTES, f"{samples} check observations")


def _declare_outputs(command: str, values: dict[str, Any], outputs: Any) -> None:
    for name, kind in OUTPUTS.get(command, {}).items():
        path = values.get(name)
        if isinstance(path, Path):
            (outputs.file if kind == "file" else outputs.directory)(path, _label(name))


def guard_command(command: str, callback: Callable[..., Any]) -> Callable[..., Any]:
    """``callback`` with its values checked and its outputs staged (typer sees the same signature)."""

    @functools.wraps(callback)
    def guarded(**values: Any) -> Any:
        _check_values(command, values)
        with command_outputs() as outputs:
            _declare_outputs(command, values, outputs)
            return callback(**values)

    return guarded
