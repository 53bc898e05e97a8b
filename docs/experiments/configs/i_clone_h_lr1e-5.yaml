# Experiment I (docs/training.md, "Held-out fit of the clone"): PPO did not lift H's clone at the paper's
# policy learning rate (mean success 0.736 before its 600 updates, 0.720 after). I starts from the same
# clone (runner.init_from) and runs the same PPO at a fifth of that learning rate. Differences from
# H's PPO phase: the lines marked "I". Started at the end of session 8, about 30 of its 600 updates done;
# never finished: run directories do not outlive a session here, and runs/clone_h.pt went with them.
# Experiment J (j_more_demos_lr1e-5.yaml) runs the same PPO phase inside one config instead.
name: exp_i_clone_h_lr1e-5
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
  learning_rate: 1.0e-5           # I: a fifth of the paper's 5e-5, to stay near the clone
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 600
  init_from: runs/clone_h.pt      # I: a copy of experiment H's pretrained.pt (the shipped policy's clone)
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10     # as after cloning: the value network first adapts to the PPO rollouts
