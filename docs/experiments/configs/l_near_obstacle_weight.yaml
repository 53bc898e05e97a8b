# Experiment L (docs/training.md, "Experiment L"): J's clone errs most near obstacles. On 20,000
# held-out states (seed 777) its accuracy is 0.352 where the gap between the robot and the nearest
# obstacle or wall is below 0.3 m (6 % of the states; mean regret 10.99 s) against 0.568 beyond 1 m
# (2.07 s), and obstacle collisions are the largest failure left on the random scenes (0.08-0.13;
# the expert's 0.008). L is J with one change: the cloning loss weighs each demonstration by how
# close its robot is to the static world (4 at contact, falling linearly to 1 at 1 m), so those rare
# states count more at the same compute. Its pretrained.pt against J's tells what the weighting does
# to the clone; the PPO phase is J's, unchanged. Differences from J: the lines marked "L".
name: exp_l_near_obstacle_weight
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
  learning_rate: 1.0e-5           # J: a fifth of the paper's 5e-5, to stay near the clone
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
  transitions: 200000            # J: twice H's 100,000
  epochs: 10
  dagger_rounds: 2                # then the student drives and the expert labels, twice
  dagger_transitions: 100000     # J: twice H's 50,000
  dagger_epochs: 4
  critic_only_iterations: 10
  soft_label_temperature: 0.5     # H; departure: softmax(-cost / 0.5 s) over the expert's action costs
  mirror: true                    # H; departure: each demonstration is also learned mirrored across the heading
  validation_transitions: 20000   # H: held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
  near_obstacle_weight: 4.0       # L: a state whose robot touches an obstacle or wall weighs 4 in the actor's loss,
  near_obstacle_gap: 1.0          # L: ... falling linearly to 1 at a gap of 1 m (departure, docs/training.md)
