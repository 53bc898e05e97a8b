"""Export a policy to ONNX and TorchScript, and check both against the torch policy."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from pedsimkit._atomic import atomic_write
from pedsimkit.policies.ppo_policy import ExportedPolicy, load_policy

__all__ = ["ExportReport", "export_policy"]

INPUT_NAMES = ["sensor_map", "ped_map", "goal"]


@dataclass
class ExportReport:
    """Paths written and how well each export agrees with the torch policy."""

    onnx_path: Path
    torchscript_path: Path
    samples: int
    onnx_max_error: float = 0.0
    torchscript_max_error: float = 0.0
    onnx_action_agreement: float = 1.0
    torchscript_action_agreement: float = 1.0
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when both exports give the torch policy's commands (within 1e-4 m/s or rad/s)."""
        return self.onnx_max_error <= 1e-4 and self.torchscript_max_error <= 1e-4

    def lines(self) -> list[str]:
        return [
            f"wrote {self.onnx_path}",
            f"wrote {self.torchscript_path}",
            f"checked on {self.samples} observations: ONNX max |diff| {self.onnx_max_error:.2e} "
            f"(same action {self.onnx_action_agreement:.1%}), TorchScript max |diff| {self.torchscript_max_error:.2e} "
            f"(same action {self.torchscript_action_agreement:.1%})",
            *self.notes,
        ]


def _check_inputs(shapes: dict[str, tuple[int, ...]], samples: int, seed: int = 0) -> list[torch.Tensor]:
    """Observation-like inputs: sparse binary maps, pedestrian velocities, goals within 10 m."""
    gen = torch.Generator().manual_seed(seed)
    sensor = (torch.rand((samples, *shapes["sensor_map"]), generator=gen) < 0.05).float()
    ped_shape = shapes.get("ped_map", (3, *shapes["sensor_map"][1:]))
    ped = torch.zeros((samples, *ped_shape))
    ped[:, 0] = (torch.rand((samples, *ped_shape[1:]), generator=gen) < 0.03).float()
    ped[:, 1:] = ped[:, :1] * (torch.rand((samples, 2, *ped_shape[1:]), generator=gen) * 2 - 1)
    goal = torch.cat(
        [torch.rand((samples, 2), generator=gen) * 20 - 10, torch.rand((samples, 1), generator=gen) * 6.28 - 3.14],
        dim=1,
    )
    return [sensor, ped, goal]


def export_policy(checkpoint: str | Path, out_dir: str | Path, samples: int = 256) -> ExportReport:
    """Write ``<checkpoint stem>.onnx`` and ``.ts`` (TorchScript) into ``out_dir`` and compare them
    with the torch policy (the actor's greedy action as :class:`LoadedPolicy` computes it).

    Inputs of both: ``sensor_map`` (B, 1, 48, 48), ``ped_map`` (B, 3, 48, 48), ``goal`` (B, 3);
    output ``commands`` (B, 2): (v m/s, w rad/s).
    """
    loaded = load_policy(checkpoint)
    module = ExportedPolicy(loaded).eval()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = _check_inputs(loaded.shapes, samples)
    # The reference is the trained actor through the same path `evaluate` uses, not the export module.
    observation = {key: inputs[INPUT_NAMES.index(key)].numpy() for key in loaded.groups}
    reference = loaded.commands(loaded.actions(observation)).astype(np.float32)
    stem = Path(checkpoint).stem
    ts_path = out_dir / f"{stem}.ts"
    onnx_path = out_dir / f"{stem}.onnx"
    scripted = torch.jit.script(module)
    # Inside a CLI command the files wait under temporary names until it succeeds: read them from there.
    ts_written = atomic_write(ts_path, lambda tmp: torch.jit.save(scripted, str(tmp)))
    example = tuple(x[:2] for x in inputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")

        def write_onnx(tmp: Path) -> None:
            torch.onnx.export(
                module,
                example,
                str(tmp),
                input_names=INPUT_NAMES,
                output_names=["commands"],
                dynamic_axes={name: {0: "batch"} for name in [*INPUT_NAMES, "commands"]},
                opset_version=17,
                dynamo=False,
            )

        onnx_written = atomic_write(onnx_path, write_onnx)
    report = ExportReport(onnx_path, ts_path, samples)
    reloaded = torch.jit.load(str(ts_written))
    with torch.inference_mode():
        ts_out = reloaded(*inputs).numpy()
    report.torchscript_max_error = float(np.max(np.abs(ts_out - reference)))
    report.torchscript_action_agreement = float(np.mean(np.all(np.abs(ts_out - reference) < 1e-6, axis=1)))
    # onnxruntime (the export extra) loads only to check an export
    import onnxruntime

    session = onnxruntime.InferenceSession(str(onnx_written), providers=["CPUExecutionProvider"])
    feed = {i.name: inputs[INPUT_NAMES.index(i.name)].numpy() for i in session.get_inputs()}
    if len(feed) < len(INPUT_NAMES):
        report.notes.append(f"ONNX graph inputs: {sorted(feed)} (unused inputs were removed by the exporter)")
    onnx_out = session.run(None, feed)[0]
    report.onnx_max_error = float(np.max(np.abs(onnx_out - reference)))
    report.onnx_action_agreement = float(np.mean(np.all(np.abs(onnx_out - reference) < 1e-6, axis=1)))
    return report
