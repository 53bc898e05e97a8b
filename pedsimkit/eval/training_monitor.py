"""What watches a training run besides ``metrics.csv``: its rerun recording and evaluation episodes.

The trainer (:func:`pedsimkit.policies.trainer.train`) takes a monitor factory instead of importing
the evaluator and the recorder, so ``policies`` never imports ``eval`` or ``viz``
(docs/architecture.md); ``pedsimkit train`` and ``reproduce --train`` pass :func:`open_training_monitor`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pedsimkit.core.plugins import get_registry
from pedsimkit.eval.runner import EVAL_SCENARIOS, evaluate

if TYPE_CHECKING:
    from pedsimkit.policies.config import TrainConfig

__all__ = ["TrainingRecording", "open_training_monitor"]

EPISODE_SCENARIO = "random-orca"
"""The scenario of the recorded evaluation episodes."""


def recording_path(rrd: str | Path, resume: bool) -> Path:
    """``logging.rrd``, or ``<name>.resumed-<n>.rrd`` beside it for a resumed run (earlier ones stay)."""
    path = Path(rrd)
    if resume and path.exists():
        n = 1
        while (candidate := path.with_name(f"{path.stem}.resumed-{n}{path.suffix}")).exists():
            n += 1
        path = candidate
    return path


class TrainingRecording:
    """A :class:`~pedsimkit.policies.trainer.TrainingMonitor` writing a rerun recording.

    Every iteration's statistics go on the ``iteration`` timeline; at every ``episode_every``-th
    checkpoint (``save_interval`` iterations apart) one evaluation of the current policy, two
    ``random-orca`` episodes of environment 0 seeded by the iteration, is recorded too.
    """

    def __init__(self, recorder: Any, episode_every: int, save_interval: int) -> None:
        self.recorder, self.episode_every, self.save_interval = recorder, episode_every, save_interval

    def on_iteration(self, iteration: int, stats: Mapping[str, float], checkpoint: Callable[[], Path]) -> None:
        self.recorder.log_scalars({k: v for k, v in stats.items() if math.isfinite(v)}, iteration=iteration)
        every = self.episode_every
        if every and iteration % (self.save_interval * every) == 0 and iteration > 0:
            self._record_episode(checkpoint(), iteration)

    def _record_episode(self, checkpoint: Path, iteration: int) -> None:
        policy = get_registry().policy("ppo", {"checkpoint": str(checkpoint)})
        self.recorder.set_iteration(iteration)
        self.recorder.begin_episode(f"evaluation episode after iteration {iteration}")
        evaluate(
            policy,
            EVAL_SCENARIOS[EPISODE_SCENARIO],
            episodes=2,
            seed=iteration,
            batch=1,
            on_step=lambda env, obs, commands, info: self.recorder.log_env_step(env, obs, None, info),
        )
        self.recorder.set_iteration(None)

    def close(self) -> None:
        self.recorder.close()


def open_training_monitor(config: TrainConfig, resume: bool) -> TrainingRecording | None:
    """The monitor of ``config.logging``: a recording at ``logging.rrd`` (None when unset)."""
    if not config.logging.rrd:
        return None
    from pedsimkit.viz import RecorderConfig, open_recorder  # rerun loads only when a recording is asked for

    recorder = open_recorder(
        recording_path(config.logging.rrd, resume), RecorderConfig(envs=[0]), recording_id=f"train-{config.name}"
    )
    return TrainingRecording(recorder, config.logging.rrd_episode_every, config.runner.save_interval)
