# Experiment L (docs/training.md, "Experiment L"): J with two changes, each aimed at one failure of J.
# 1. Obstacle collisions, the largest failure left on the random scenes (0.08-0.13; the expert's
#    0.008): J's clone errs most near obstacles (held-out accuracy 0.352 where the gap to the nearest
#    obstacle or wall is below 0.3 m, 6 % of the states, mean regret 10.99 s; 0.568 and 2.07 s beyond
#    1 m). L's cloning loss weighs each demonstration by how close its robot is to the static world
#    (4 at contact, falling linearly to 1 at 1 m). Its pretrained.pt against J's tells what that does.
# 2. Robot-robot collisions on the circular scenes (J: 0.252 on circular-orca, 0.112 on circular-sfm).
#    Evaluation starts both robots of a scene together, opposite each other; training re-sampled a
#    scene only every 1,000 steps and respawned a finished robot at a random point of the circle, so
#    only 14 % of J's circular-orca training episodes (64 of 446, greedy, scene seed 4242) started
#    like evaluation's. J hits the other robot in 0.188 of those and in 0.026 of the others. L
#    re-samples every scene after 200 steps (one episode's limit): 64 % of the episodes start together.
# The PPO phase is otherwise J's. Differences from J: the lines marked "L".
name: exp_l_obstacle_weight_scene_reset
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
