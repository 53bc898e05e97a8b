"""Visualisation: rerun recordings of episodes and PNG trajectory pictures (docs/visualisation.md).

- :class:`Recorder` logs environments of a batch to a ``.rrd`` file (``pedsimkit view`` opens it);
  :class:`NullRecorder` is the same interface doing nothing; :func:`open_recorder` picks one.
- :class:`EpisodeTrace` collects an episode's positions; :func:`save_trajectory_png` draws them
  like the paper's Fig. 4.
"""

from pedsimkit.viz._frame import Event, RobotRows
from pedsimkit.viz.blueprint import Layout, default_blueprint
from pedsimkit.viz.colors import ROBOT_COLOR, strategy_color
from pedsimkit.viz.config import RecorderConfig
from pedsimkit.viz.png import EpisodeTrace, draw_trajectories, save_trajectory_png
from pedsimkit.viz.recorder import BaseRecorder, NullRecorder, Recorder, open_recorder

__all__ = [
    "ROBOT_COLOR",
    "BaseRecorder",
    "EpisodeTrace",
    "Event",
    "Layout",
    "NullRecorder",
    "Recorder",
    "RecorderConfig",
    "RobotRows",
    "default_blueprint",
    "draw_trajectories",
    "open_recorder",
    "save_trajectory_png",
    "strategy_color",
]
