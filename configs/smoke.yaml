# An empty room, one robot, a goal 1-2 m away in any direction: trains 40 small iterations in minutes.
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
  max_episode_steps: 60
policy:
  variant: psd
  network: {channels: [8, 16, 16], feature_dim: 64, hidden_dims: [64, 64]}
algorithm:
  learning_rate: 1.0e-3
  critic_learning_rate: 1.0e-3
  num_learning_epochs: 8
  num_mini_batches: 4
runner:
  iterations: 40
  transitions_per_update: 512
  save_interval: 5
