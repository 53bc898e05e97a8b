"""Helpers shared by several test directories (importable because pytest's ``pythonpath`` has ``tests``).

- :mod:`testsupport.cli`: the real ``pedsimkit`` command in a subprocess;
- :mod:`testsupport.bags`: SPENCER ROS1/ROS2 bags written with rosbags, with their ground truth;
- :mod:`testsupport.tracks`: synthetic replay datasets written through :mod:`pedsimkit.io`;
- :mod:`testsupport.training`: the tiny training config of the tests that train.
"""
