# PPO-PSC (paper, Table 2): sensor map + pedestrian map, continuous (v, w) actions;
# the paper's training mixture {random, circular} x {ORCA, SFM}.
# Same training procedure, budget and seed as configs/ppo_psd_mixed.yaml (unicycle-ORCA cloning,
# 2 DAgger rounds, 600 PPO updates at the paper's learning rates); only the line(s) named differ.
# Measured full run (the policy shipped as pedsimkit/data/ppo_psc_mixed.pt): 78 min of pretraining + 152 min of PPO = 3.8 h
# wall on this project's 2-core VM while a second training shared it (one core each, other work beside).
name: ppo_psc_mixed
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: sfm, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: sfm, count: 4}
  action: continuous             # the difference: Gaussian (v, w) head, cloned by mean squared error
  max_episode_steps: 200          # paper, Table I
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5}   # paper, Sec. IV-A
policy:
  variant: psc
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
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  expert: orca-unicycle           # ORCA with perfect sensing, steered by the unicycle robot
  transitions: 100000
  epochs: 10
  dagger_rounds: 2                # then the student drives and the expert labels, twice
  dagger_transitions: 50000
  dagger_epochs: 4
  critic_only_iterations: 10
