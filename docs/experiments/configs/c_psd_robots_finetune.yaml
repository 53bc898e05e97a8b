# Experiment C (docs/training.md, "The Table 2 ablation"): the shipped PPO-PSD fine-tuned with PPO
# while the other robots are drawn in its pedestrian map (`ped-map: {robots: true}`). Zero-shot, that
# map alone lifted the circular scenes from 0.62/0.55 to 0.73/0.75; this run asks how much PPO adds.
# Differences from configs/ppo_psd_mixed.yaml: the two lines marked "departure" and no demonstrations.
name: exp_c_psd_robots_finetune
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
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
  init_from: pedsimkit/data/ppo_psd_mixed.pt   # departure: the shipped PPO-PSD's actor; a fresh critic
pretrain:
  critic_only_iterations: 20      # the critic is new: let it learn the policy's returns first
