"""The optional pictures of a run: a rerun recording (``.rrd``) and a PNG of the trajectories.

One class serves both ways a run is stepped: :meth:`RunRecording.on_world_step` for a plain
simulation (``pedsimkit simulate``: environment 0 of a :class:`~pedsimkit.core.world.World`) and
:meth:`RunRecording.on_env_step` for an evaluation's batched env (``pedsimkit evaluate``:
environment 0 with the policy's :meth:`~pedsimkit.core.policy.Policy.details`, the PNG of its first
scene). Both files are written to staged temporaries (:func:`pedsimkit._atomic.staged_path`), moved
into place only when the whole command succeeds; the PNG is drawn only if the run completed.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Any

from pedsimkit._atomic import staged_path
from pedsimkit.core.policy import Policy
from pedsimkit.core.world import StepEvents, World
from pedsimkit.viz.config import RecorderConfig
from pedsimkit.viz.png import EpisodeTrace, save_trajectory_png
from pedsimkit.viz.recorder import BaseRecorder, Recorder

__all__ = ["RunRecording"]


class RunRecording:
    """The ``--rrd`` recording and ``--png`` picture of one run (either may be None).

    Args:
        rrd: rerun recording to write, or None.
        png: trajectory picture to write, or None.
        recording_id: the recording's id and the picture's title (None: a fresh id, no title).
        config: what the recording holds (None: :class:`RecorderConfig`'s defaults).
        policy: the evaluated policy, whose ``details`` (action probabilities, mean, std, value)
            go into the recording beside each step.

    Use as a context manager; :meth:`finish` (called on exit) closes the recording, draws the
    picture and returns the files written.
    """

    def __init__(
        self,
        rrd: Path | None,
        png: Path | None,
        *,
        recording_id: str | None = None,
        config: RecorderConfig | None = None,
        policy: Policy[Any] | None = None,
    ) -> None:
        self.rrd, self.png, self.recording_id = rrd, png, recording_id
        self.config, self.policy = config, policy
        self._recorder: BaseRecorder | None = None
        self._trace: EpisodeTrace | None = None
        self._first_scene: object | None = None
        self._finished = False

    @property
    def active(self) -> bool:
        """True when there is anything to write (otherwise the run needs no step hook)."""
        return self.rrd is not None or self.png is not None

    def _open_recorder(self) -> BaseRecorder:
        if self._recorder is None:
            assert self.rrd is not None
            self._recorder = Recorder(staged_path(self.rrd), self.config, recording_id=self.recording_id)
        return self._recorder

    def on_world_step(self, world: World, events: StepEvents | None) -> None:
        """A simulation's step (``events`` None before the first): environment 0, every agent."""
        if self.rrd is not None:
            self._open_recorder().log_world(world, events)
        if self.png is not None:
            if self._trace is None:
                self._trace = EpisodeTrace(world.state)
            else:
                self._trace.add(world.state)

    def on_env_step(self, env: Any, observation: dict[str, Any], commands: Any, info: Any) -> None:
        """An evaluation's step of a batched env (``pedsimkit.eval.evaluate``'s ``on_step``)."""
        if self.rrd is not None:
            details = self.policy.details(observation) if self.policy is not None and observation else {}
            # The recorder's name for a categorical head's distribution is ``action_probs``.
            policy_info = {("action_probs" if k == "probabilities" else k): v for k, v in details.items()} or None
            self._open_recorder().log_env_step(env, observation, None, info, policy_info=policy_info)
        if self.png is not None:
            scene = env.world.scenes[0]
            if self._trace is None:
                self._trace, self._first_scene = EpisodeTrace(env.world.state, 0), scene
            if scene is self._first_scene and env.world.state.robots.present[0].any():
                self._trace.add(env.world.state)

    def finish(self, completed: bool = True) -> list[Path]:
        """Close the recording; draw the picture if the run ``completed``. Returns the files written."""
        if self._finished:
            return []
        self._finished = True
        written = []
        if self._recorder is not None:
            self._recorder.close()  # the staged file is moved into place, or removed, with the command's outputs
            assert self.rrd is not None
            written.append(self.rrd)
        if completed and self.png is not None and self._trace is not None:
            save_trajectory_png(self._trace, staged_path(self.png), title=self.recording_id)
            written.append(self.png)
        return written

    def __enter__(self) -> RunRecording:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.finish(completed=exc_type is None)
