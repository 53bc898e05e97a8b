"""Data-parallel training under ``torchrun``: ranks, process group, and the few collectives pedsimkit needs.

``torchrun --standalone --nproc_per_node=N -m pedsimkit.cli.main train CONFIG`` starts N processes
that each own a share of the config's environments (seeded ``seed + rank``) and a copy of the
networks. rsl-rl averages the gradients of every PPO mini-batch across ranks, so the parameters stay
identical; on CPU the collectives run over gloo, on CUDA over NCCL. Only rank 0 writes the run
directory (docs/training.md, "Data-parallel training").
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

import torch

from pedsimkit.errors import ConfigError

__all__ = [
    "Ranks",
    "average_gradients",
    "barrier",
    "global_min",
    "global_sum",
    "global_sums",
    "init_process_group",
    "is_distributed",
    "process_ranks",
    "rank_device",
    "share_of",
]


@dataclass(frozen=True)
class Ranks:
    """Where this process stands among the ranks of a ``torchrun`` job (1 rank without torchrun)."""

    world_size: int
    rank: int
    local_rank: int
    local_world_size: int

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that writes files and prints."""
        return self.rank == 0


def _int_variable(name: str, default: int) -> int:
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        return int(raw)
    except ValueError:
        raise ConfigError(f"environment variable {name}={raw!r} is not an integer (set by torchrun)") from None


def process_ranks() -> Ranks:
    """Read ``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK`` and ``LOCAL_WORLD_SIZE`` as torchrun sets them.

    Raises:
        ConfigError: a variable is not an integer or the ranks are inconsistent (names the variable).
    """
    world_size = _int_variable("WORLD_SIZE", 1)
    rank = _int_variable("RANK", 0)
    local_rank = _int_variable("LOCAL_RANK", 0)
    local_world_size = _int_variable("LOCAL_WORLD_SIZE", world_size)
    if world_size < 1:
        raise ConfigError(f"environment variable WORLD_SIZE={world_size} must be >= 1")
    if not 0 <= rank < world_size:
        raise ConfigError(f"environment variable RANK={rank} must be in [0, WORLD_SIZE={world_size})")
    if not 0 <= local_rank < max(local_world_size, 1):
        raise ConfigError(f"environment variable LOCAL_RANK={local_rank} must be in [0, LOCAL_WORLD_SIZE)")
    if world_size > 1 and ("MASTER_ADDR" not in os.environ or "MASTER_PORT" not in os.environ):
        raise ConfigError(
            f"WORLD_SIZE={world_size} but MASTER_ADDR/MASTER_PORT are not set: start data-parallel training "
            "with torchrun (docs/training.md), or unset WORLD_SIZE"
        )
    return Ranks(world_size, rank, local_rank, max(local_world_size, 1))


def rank_device(device: str, ranks: Ranks) -> str:
    """The device of this rank: ``cuda:LOCAL_RANK`` for a CUDA config under torchrun, else ``device``."""
    if ranks.world_size > 1 and device.startswith("cuda"):
        return f"cuda:{ranks.local_rank}"
    return device


def init_process_group(device: str, ranks: Ranks) -> None:
    """Join the job's process group (once): NCCL for CUDA devices, gloo for the CPU."""
    if torch.distributed.is_initialized():
        return
    backend = "nccl" if device.startswith("cuda") else "gloo"
    if backend == "nccl":
        torch.cuda.set_device(int(device.split(":", 1)[1]) if ":" in device else ranks.local_rank)
    torch.distributed.init_process_group(backend=backend, rank=ranks.rank, world_size=ranks.world_size)


def is_distributed() -> bool:
    """True inside an initialised process group of more than one rank."""
    return torch.distributed.is_initialized() and torch.distributed.get_world_size() > 1


def _all_reduced(tensor: torch.Tensor, op: torch.distributed.ReduceOp.RedOpType) -> torch.Tensor:
    """``tensor`` reduced over all ranks, on the CPU (NCCL reduces on the GPU)."""
    if torch.distributed.get_backend() == "nccl":
        tensor = tensor.cuda()
    torch.distributed.all_reduce(tensor, op=op)
    return tensor.cpu()


def _reduce_int(value: int, op: torch.distributed.ReduceOp.RedOpType) -> int:
    if not is_distributed():
        return value
    return int(_all_reduced(torch.tensor([value], dtype=torch.int64), op).item())


def global_min(value: int) -> int:
    """The smallest ``value`` over all ranks (the value itself without a process group)."""
    return _reduce_int(value, torch.distributed.ReduceOp.MIN)


def global_sum(value: int) -> int:
    """The sum of ``value`` over all ranks (the value itself without a process group)."""
    return _reduce_int(value, torch.distributed.ReduceOp.SUM)


def global_sums(values: list[float]) -> list[float]:
    """Each of ``values`` summed over all ranks, in float64 (the values themselves without a process group)."""
    if not is_distributed():
        return list(values)
    summed = _all_reduced(torch.tensor(values, dtype=torch.float64), torch.distributed.ReduceOp.SUM)
    return [float(v) for v in summed]


def average_gradients(parameters: Iterable[torch.nn.Parameter]) -> None:
    """Average the gradients of ``parameters`` over all ranks, in one flat all-reduce.

    A parameter without a gradient on this rank counts as a zero gradient, so every rank reduces a
    buffer of the same size.
    """
    if not is_distributed():
        return
    params = [p for p in parameters if p.requires_grad]
    for p in params:
        if p.grad is None:
            p.grad = torch.zeros_like(p)
    flat = torch.cat([p.grad.reshape(-1) for p in params if p.grad is not None])
    torch.distributed.all_reduce(flat)
    flat /= torch.distributed.get_world_size()
    offset = 0
    for p in params:
        assert p.grad is not None
        count = p.grad.numel()
        p.grad.copy_(flat[offset : offset + count].view_as(p.grad))
        offset += count


def barrier() -> None:
    """Wait for every rank (no-op without a process group)."""
    if is_distributed():
        torch.distributed.barrier()


def share_of(count: int, ranks: Ranks) -> int:
    """This rank's share when ``count`` items are dealt out to the ranks in turn."""
    return count // ranks.world_size + (1 if ranks.rank < count % ranks.world_size else 0)
