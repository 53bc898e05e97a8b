# Experiment H (docs/training.md, "Held-out fit of the clone"): experiment G's recipe plus mirrored
# demonstrations and soft labels. Held-out scoring of E's clone (docs/experiments/clone_fit.py, 20,000
# expert-driven states on scene seed 777) gave accuracy 0.414 against 0.73-0.78 on its training data:
# the clone fails to generalise. H doubles the demonstrations by symmetry (pretrain.mirror), learns
# the expert's preference over all 28 actions instead of its one best (soft_label_temperature 0.5 s:
# the best action then carries 0.61 of the target on average, measured on 3,000 states), and scores
# the clone on 20,000 held-out expert steps after every epoch (validation_transitions: a measurement,
# never learned from). Differences from G: the lines marked "H".
name: exp_h_mirror_soft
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
  soft_label_temperature: 0.5     # H; departure: softmax(-cost / 0.5 s) over the expert's action costs
  mirror: true                    # H; departure: each demonstration is also learned mirrored across the heading
  validation_transitions: 20000   # H: held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
