# Experiment E (docs/training.md, "The proximity penalty"): experiment D (the whole PPO-PSD recipe with the
# other robots drawn in the pedestrian map) cloned from `lookahead-unicycle` instead of
# `orca-unicycle`. The look-ahead expert picks among the student's own 28 actions (0.86-0.99 greedy
# success on the four scenarios against orca-unicycle's 0.81 through the nearest action), so the
# two measured limits of the shipped recipe, robot-robot collisions on the circular scenes and the
# imitation ceiling, are both addressed. Differences from configs/ppo_psd_mixed.yaml: the lines
# marked "departure" and the name.
# Run in session 7 on 2 torchrun ranks: pretraining 27.4 min (expert success 0.85 on the
# demonstrations, clone accuracy 0.73, DAgger students 0.32 / 0.30), then stopped: its PPO phase is
# experiment E2 (the same clone through runner.init_from, one process).
name: exp_e_psd_robots_lookahead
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
pretrain:
  expert: lookahead-unicycle      # departure: picks among the 28 actions by a 3 s rollout of each (docs/training.md)
  transitions: 100000
  epochs: 10
  dagger_rounds: 2                # then the student drives and the expert labels, twice
  dagger_transitions: 50000
  dagger_epochs: 4
  critic_only_iterations: 10
