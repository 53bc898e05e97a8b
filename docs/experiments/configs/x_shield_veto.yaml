# Experiment X (docs/training.md, "The shield's vetoes in PPO's loss"): L's policy fine-tuned by PPO
# with the action shield's vetoes in the loss. With a 0.6 s shield at inference L reaches 0.818 /
# 0.908 / 0.904 / 0.976 against 0.748 / 0.800 / 0.862 / 0.894 without (500 episodes per scenario,
# seed 0); X asks whether the network can learn what the shield refuses, so that it needs no
# shield. PPO's loss also holds coef x -log(sum of pi over the actions the shield lets through),
# the shield checked on each mini-batch's own maps (algorithm.shield_veto). Rollouts stay
# unshielded (on-policy). The lines marked "X" are the differences from L's PPO phase.
# Measured (session 18): stopped after update 313 of 400 (32 min), its validation curve flat
# since update 60; update 310, 500 greedy episodes per scenario (seed 0): 0.764 / 0.824 / 0.858 /
# 0.978, the random scenes' time-outs doubled. Not kept.
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/x_shield_veto.yaml --device cpu --run-dir runs/exp_x_shield_veto
name: exp_x_shield_veto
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
  shield_veto: {coef: 1.0, horizon: 0.6, margin: 0.05, movers: true}   # X: + 1.0 x -log P(actions a 0.6 s shield allows) (departure)
runner:
  iterations: 400                 # X: 20 critic-only updates, then 380 with the actor
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  keep_checkpoints: 50            # X: every 10th kept, to evaluate along the way
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
  init_from: pedsimkit/data/ppo_psd_mixed_base.pt   # X: L's policy (the shipped PPO-PSD of sessions 10-17; its actor only)
pretrain:
  critic_only_iterations: 20      # X: L's file holds no critic: a fresh one learns L's returns first
