"""Visualisation: rerun recordings of episodes and PNG trajectory pictures (docs/visualisation.md).

- :class:`Recorder` logs environments of a batch to a ``.rrd`` file (``pedsimkit view`` opens it);
  :class:`NullRecorder` is the same interface doing nothing; :func:`open_recorder` picks one.
- :class:`RunRecording`: the ``--rrd``/``--png`` outputs of ``simulate`` and ``evaluate``.
- :class:`EpisodeTrace` collects an episode's positions; :func:`save_trajectory_png` draws them
  like the paper's Fig. 4.
"""

from pedsimkit.viz._frame import Event, RobotRows
from pedsimkit.viz._layers import scene_polygons
from pedsimkit.viz._panels import ChannelStyle, map_channels, render_channel
from pedsimkit.viz.blueprint import Layout, default_blueprint
from pedsimkit.viz.colors import ROBOT_COLOR, strategy_color
from pedsimkit.viz.config import RecorderConfig
from pedsimkit.viz.png import EpisodeTrace, draw_trajectories, save_trajectory_png
from pedsimkit.viz.recorder import BaseRecorder, NullRecorder, Recorder, open_recorder
from pedsimkit.viz.run_outputs import RunRecording

__all__ = [
    "ROBOT_COLOR",
    "BaseRecorder",
    "ChannelStyle",
    "EpisodeTrace",
    "Event",
    "Layout",
    "NullRecorder",
    "Recorder",
    "RecorderConfig",
    "RobotRows",
    "RunRecording",
    "default_blueprint",
    "draw_trajectories",
    "map_channels",
    "open_recorder",
    "render_channel",
    "save_trajectory_png",
    "scene_polygons",
    "strategy_color",
]
