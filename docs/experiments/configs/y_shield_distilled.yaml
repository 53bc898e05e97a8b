# Experiment Y (docs/training.md, "Distilling the shield into the network"): L's network taught by
# L with its 0.6 s action shield. With the shield at inference L reaches 0.818 / 0.908 / 0.904 /
# 0.976 (500 episodes per scenario, seed 0); X's penalty inside PPO's loss took only part of that
# into the network and made it timid on the random scenes. Y instead runs the demonstration
# pretraining from L's weights (runner.init_from with pretrain.expert) with the shielded L as the
# expert: first it drives and labels, then two DAgger rounds in which the student drives and the
# shielded L labels every state with the action it would take. The labels are hard (the shield's
# choice); PPO then only fits a critic (20 critic-only iterations: the actor is the distilled one).
# The lines marked "Y" are the differences from L's recipe.
# Measured (session 18): the held-out agreement with the teacher fell to 0.83 in the first epoch;
# after the first phase 0.755 / 0.825 / 0.850 / 0.935 on validation scenes (seed 12345, 200
# episodes per scenario); stopped during the first DAgger round (14 min in). Not kept.
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/y_shield_distilled.yaml --device cpu --run-dir runs/exp_y_shield_distilled
name: exp_y_shield_distilled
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
  learning_rate: 1.0e-4           # Y: a tenth of the cloning default, since the student starts at its teacher's network
  dagger_rounds: 2                # then the student drives and the shielded L labels, twice
  dagger_transitions: 100000
  dagger_epochs: 4
  critic_only_iterations: 20      # Y: L's file holds no critic; the critic fits L's returns, the actor stays
  validation_transitions: 20000   # held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
