# Experiment K (docs/training.md, "Mirrored PPO samples"): J's PPO phase with algorithm.mirror. It starts
# from J's clone (runner.init_from: a copy of J's pretrained.pt) and runs J's PPO (lr 1e-5) with every
# rollout sample also learned mirrored, at the same compute: 2 epochs over twice the samples instead
# of 4 over the rollout. K against J's policy.pt tells what mirrored PPO samples do. Differences
# from J's PPO phase: the lines marked "K".
name: exp_k_clone_j_mirrored_ppo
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
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5, distance: center}   # paper, Sec. IV-A; departure: d_min between centres (the default measures surfaces)
policy:
  variant: psd
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 1.0e-5           # J: a fifth of the paper's 5e-5, to stay near the clone
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 2          # K: half of J's 4, over twice the samples
  num_mini_batches: 4
  entropy_coef: 0.005
  mirror: true                    # K; departure: every rollout sample is also learned mirrored
runner:
  iterations: 600
  init_from: runs/clone_j.pt      # K: a copy of experiment J's pretrained.pt
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10     # as after cloning: the value network first adapts to the PPO rollouts
