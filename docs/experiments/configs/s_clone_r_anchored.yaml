# Experiment S (docs/training.md, "Experiment S"): R's clone fine-tuned by PPO with an anchor to it.
# R's clone hits the other robot in 0.024 / 0.048 of circular-orca / circular-sfm episodes; 240 PPO
# updates later R's policy did so in 0.22 of 200 circular-orca episodes (seed 0). L's PPO moved its
# policy far from L's clone: KL(final || clone) 1.99 nats on circular-orca states and 1.16 on
# random-orca ones, and the two agree on the best action in a third of the states. S runs R's PPO
# phase from R's pretrained.pt (runner.init_from) with algorithm.clone_kl 0.1: PPO's loss also holds
# 0.1 x KL(pi || R's clone), so it may still change the policy where that pays, but pays for moving
# probability onto actions the clone gave almost none. The lines marked "S" are the differences
# from R's PPO phase (R's pretrain section is replaced by init_from).
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/s_clone_r_anchored.yaml --device cpu --run-dir runs/exp_s_clone_r_anchored
name: exp_s_clone_r_anchored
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
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5, distance: center}   # paper, Sec. IV-A; departure: d_min between centres (the default measures surfaces)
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
  clone_kl: 0.1                   # S: + 0.1 x KL(pi || the clone PPO starts from) in PPO's loss (departure)
runner:
  iterations: 600
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
  init_from: runs/exp_r_regret_loss/pretrained.pt   # S: R's clone (R's pretrain section, run once)
pretrain:
  critic_only_iterations: 10      # as R: the critic learns the student's returns first
