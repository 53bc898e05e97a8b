# Experiment M (docs/training.md, "Experiment L"): L's PPO phase with one change. The proximity
# penalty's d_min counts the other robots too (reward.robots_in_d_min), so passing the other robot
# closely costs as much as passing a pedestrian. The hypothesis: without it, PPO lowers its penalty
# by trading pedestrian collisions for robot-robot ones (J on circular-orca: pedestrian collisions
# 0.184 -> 0.106, robot-robot 0.076 -> 0.252). M starts from L's clone (runner.init_from: a copy of
# L's pretrained.pt), so M against L's policy.pt tells what the option does. Differences from L's
# PPO phase: the lines marked "M".
name: exp_m_clone_l_robots_in_d_min
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: sfm, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: sfm, count: 4}
  action: discrete
  sensors:                        # departure: the other robots are drawn in the pedestrian map too
    sensor-map: {}
    ped-map: {robots: true}
    goal: {}
  max_episode_steps: 200          # paper, Table I
  scene_max_steps: 200            # L: every scene re-sampled after 200 steps, so most episodes start together as in evaluation (default 1000)
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5, distance: center, robots_in_d_min: true}   # paper, Sec. IV-A; departure: d_min between centres (the default measures surfaces); M: d_min counts the other robots too (departure)
policy:
  variant: psd
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 1.0e-5           # J: a fifth of the paper's 5e-5, to stay near the clone
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 600
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  init_from: runs/clone_l.pt      # M: a copy of experiment L's pretrained.pt
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10     # as after cloning: the value network first adapts to the PPO rollouts
