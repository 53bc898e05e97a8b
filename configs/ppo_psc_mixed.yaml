# PPO-PSC (paper, Table 2): sensor map + pedestrian map, continuous (v, w) actions; the paper's
# training mixture {random, circular} x {ORCA, SFM}. Trained with PPO-PSD's recipe
# (configs/ppo_psd_mixed_base.yaml, experiment L): this is that config with continuous actions and one
# line less (soft labels need the expert's costs over the 28 discrete actions, so the continuous
# head clones the expert's chosen (v, w) by mean squared error), and nothing else changed; PPO-PSD (stage 1)
# against PPO-PSC is a like-for-like test of "discrete actions beat continuous ones", PPO-PSC
# against PPO-SD of "the pedestrian map helps". The shipped policy (pedsimkit/data/ppo_psc_mixed.pt)
# is the output of this recipe, run as experiment V (docs/training.md):
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train configs/ppo_psc_mixed.yaml --device cpu
# It ran in two attempts (the first stopped with its session and was continued with --resume), so
# metrics.csv ends at 7,202 s; its phases took about 111 min on this project's 2-core VM (cloning and
# the first DAgger round 45 min with two CI runs beside them, the second round 18 min, 600 PPO updates
# 48 min). Greedy success on 500 episodes per scenario (seed 0): 0.606 / 0.628 / 0.714 / 0.734
# (random-ORCA, circular-ORCA, random-SFM, circular-SFM), 0.974 on robots-circular. Departures from
# the paper's procedure are PPO-PSD's, marked "departure" below and listed in docs/report/report.md.
name: ppo_psc_mixed
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: sfm, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: sfm, count: 4}
  action: continuous              # the difference from PPO-PSD: Gaussian (v, w) head, cloned by mean squared error
  sensors:                        # departure: the other robots are drawn in the pedestrian map too
    sensor-map: {}
    ped-map: {robots: true}
    goal: {}
  max_episode_steps: 200          # paper, Table I
  scene_max_steps: 200            # L: every scene re-sampled after 200 steps, so most episodes start together as in evaluation (default 1000)
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5, distance: center}   # paper, Sec. IV-A; departure: d_min between centres (the default measures surfaces)
policy:
  variant: psc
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
  mirror: true                    # H; departure: each demonstration is also learned mirrored across the heading
  validation_transitions: 20000   # H: held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
  near_obstacle_weight: 4.0       # departure: a state whose robot touches an obstacle or wall weighs 4 in the actor's loss,
  near_obstacle_gap: 1.0          # L: ... falling linearly to 1 at a gap of 1 m (departure, docs/training.md)
