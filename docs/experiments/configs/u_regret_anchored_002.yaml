# Experiment U (docs/training.md, "Experiment U"): T with a fifth of the anchor. With
# algorithm.clone_kl 0.1, T's policy stayed within 0.03-0.06 nats of R's clone (its logged
# clone_kl; L's free PPO ended 1.99 nats from its clone on circular-orca states): it lifted the
# clone on random-orca, circular-orca and random-sfm (0.700 / 0.810 / 0.796 -> 0.740 / 0.840 /
# 0.822), lost on circular-sfm (0.912 -> 0.876) and reached only 0.852 on robots-circular (L
# 0.998), all on 500 episodes (seed 0). U leaves PPO five times freer. Everything else is T's
# (R's recipe); the line marked "U" is the only difference. Run as T's continuation from its
# pretrained.pt (the same seed gives the same clone: T's held-out accuracy and regret equal R's
# to four digits):
#   mkdir -p runs/exp_u_regret_anchored_002 && cp runs/exp_t_regret_anchored/pretrained.pt runs/exp_u_regret_anchored_002/
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/u_regret_anchored_002.yaml --device cpu --run-dir runs/exp_u_regret_anchored_002 --resume
# (without the copy and --resume the same command runs the pretraining first, 49 min).
name: exp_u_regret_anchored_002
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
  clone_kl: 0.02                  # U: + 0.02 x KL(pi || the clone PPO starts from) in PPO's loss (T: 0.1; departure)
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
  regret_weight: 0.1              # R: + 0.1/s x the clone's expected regret under the expert's action costs (departure)
