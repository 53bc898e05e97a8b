# Experiment E2 (docs/training.md, "The proximity penalty"): experiment E's clone (lookahead-unicycle
# expert, other robots in the pedestrian map), then 600 PPO updates with the paper's reward exactly
# as E would run them. Beside F, which differs only in the reward's `distance` line, it asks
# whether the proximity penalty measured on surface gaps is what keeps PPO from improving a clone.
# Differences from configs/ppo_psd_mixed.yaml: the lines marked "departure", `runner.init_from`
# (the clone) and the name.
name: exp_e2_clone_e_paper_reward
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
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5}   # paper, Sec. IV-A
policy:
  variant: psd
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 5.0e-5           # paper, Table I (fine-tuning the cloned policy)
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 600
  init_from: runs/clone_e.pt      # a copy of experiment E's pretrained.pt: the same clone for E2 and F
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10     # as after cloning: the value network first adapts to the PPO rollouts
