# Experiment Y2 (docs/training.md, "Distilling the shield into the network"): Y with soft labels.
# Y's hard labels (the shield's one choice) pulled L's network away from its own preferences: on
# held-out states its agreement with its teacher fell from L's 0.95 to 0.83 in the first epoch
# and stayed there. Here the shielded L labels each state with its whole distribution as the
# shield leaves it (L's probabilities, the vetoed actions removed, renormalised: the ppo expert's
# action costs are -log of those, and soft_label_temperature 1 teaches them as they are), so the
# student starts at its loss's minimum wherever nothing is vetoed. The lines marked "Y2" are the
# differences from Y.
# Measured (session 18): 26 min (metrics.csv ends at 1,548 s); 500 greedy episodes per scenario
# (seed 0): 0.780 / 0.762 / 0.876 / 0.934 (L: 0.748 / 0.800 / 0.862 / 0.894). Not kept.
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/y2_shield_distilled_soft.yaml --device cpu --run-dir runs/exp_y2_shield_distilled_soft
name: exp_y2_shield_distilled_soft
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
  learning_rate: 1.0e-5           # J: a fifth of the paper's 5e-5 (unused: the actor is frozen in Y's PPO phase)
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 20                  # Y: all critic-only (pretrain.critic_only_iterations): the distilled actor is the policy
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
  init_from: pedsimkit/data/ppo_psd_mixed_base.pt   # Y: L's policy (its actor only); the pretraining starts from it
pretrain:
  expert: ppo                     # Y: L with its 0.6 s action shield labels the states (departure)
  expert_params: {checkpoint: pedsimkit/data/ppo_psd_mixed_base.pt, shield_horizon: 0.6}
  transitions: 100000             # Y: the shielded L drives first
  epochs: 4
  batch_size: 256
  learning_rate: 3.0e-5           # Y2: 3e-5 (Y: 1e-4): Adam moves every weight by about this per step, even at the loss's minimum
  dagger_rounds: 2                # then the student drives and the shielded L labels, twice
  dagger_transitions: 100000
  dagger_epochs: 4
  critic_only_iterations: 20      # Y: L's file holds no critic; the critic fits L's returns, the actor stays
  validation_transitions: 20000   # held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
  soft_label_temperature: 1.0     # Y2: the shielded L's distribution as the label (departure)
