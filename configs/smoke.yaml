# An empty room, one robot per scene, a goal 1-2 m away in any direction: 40 small updates in about 30 s
# on two idle cores, during which evaluated success rises from about 0.03 to 0.4 or more.
# Used by the tests and as a quick check that the whole training path works.
name: smoke
seed: 0
env:
  groups:
    - {scenario: empty, behavior: static, count: 16, scenario_params: {goal_distance: [1.0, 2.0], heading_noise: 3.14159}}
  sensors:
    sensor-map: {laser: {beams: 240}}
    ped-map: {}
    goal: {}
  max_episode_steps: 100         # 2 m plus a half turn takes about 70 steps at 0.6 m/s and 0.9 rad/s
policy:
  variant: psd
  network: {channels: [8, 16, 16], strides: [2, 1, 1], feature_dim: 64, hidden_dims: [64, 64]}
algorithm:
  learning_rate: 1.0e-3
  critic_learning_rate: 1.0e-3
  num_learning_epochs: 8
  num_mini_batches: 4
runner:
  iterations: 40
  transitions_per_update: 512
  save_interval: 5
