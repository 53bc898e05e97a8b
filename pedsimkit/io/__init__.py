"""Real recordings: ROS bag import, the replay dataset, and ETH/UCY trajectories as SPENCER bags.

- :func:`import_bag` reads ROS1 ``.bag`` files or one ROS2 (sqlite3 / mcap) bag with SPENCER,
  pedsim or people_msgs tracks, tf / odometry, laser scans and velocity commands, and makes the
  per-frame egocentric maps with the simulator's own rasterisers (:mod:`pedsimkit.sensors.maps`).
- :class:`Dataset` / :func:`load_dataset`: the ``.npz`` format (docs/datasets.md).
- :func:`read_trajectories` / :func:`write_trajectory_bag`: ETH/UCY text files -> SPENCER bags.
- :class:`SpencerBagWriter`: write SPENCER-format bags (exact definitions) in all three storages.
"""

from pedsimkit.io._bagreader import Bag, TopicInfo
from pedsimkit.io._bagwriter import SPENCER_TRACKS_TOPIC, SpencerBagWriter
from pedsimkit.io._dataset import (
    DATASET_KEYS,
    DATASET_VERSION,
    OPTIONAL_KEYS,
    Dataset,
    KeySpec,
    load_dataset,
    sniff_recording,
)
from pedsimkit.io._importer import ImportOptions, ImportResult, import_bag, list_topics
from pedsimkit.io._trajectories import (
    EgoPedestrian,
    PathFollower,
    Trajectories,
    VirtualRobot,
    read_trajectories,
    write_trajectory_bag,
)
from pedsimkit.io.trajectory_files import write_trajectories

__all__ = [
    "DATASET_KEYS",
    "DATASET_VERSION",
    "OPTIONAL_KEYS",
    "SPENCER_TRACKS_TOPIC",
    "Bag",
    "Dataset",
    "EgoPedestrian",
    "ImportOptions",
    "ImportResult",
    "KeySpec",
    "PathFollower",
    "SpencerBagWriter",
    "TopicInfo",
    "Trajectories",
    "VirtualRobot",
    "import_bag",
    "list_topics",
    "load_dataset",
    "read_trajectories",
    "sniff_recording",
    "write_trajectories",
    "write_trajectory_bag",
]
