# Stage 1 of PPO-PSD (discrete actions, sensor map + pedestrian map) on the paper's training
# mixture: {random, circular} x {ORCA, SFM}. Its output (pedsimkit/data/ppo_psd_mixed_base.pt) is
# policy L of docs/training.md, the shipped PPO-PSD of sessions 10-18; stage 2
# (configs/ppo_psd_mixed.yaml) distils L with its action shield into L's network, and that is the
# shipped PPO-PSD now. PPO-SD, PPO-PSC, PPO-ORCA and PPO-SFM are trained with this recipe. On this
# project's 2-core CPU,
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train configs/ppo_psd_mixed_base.yaml --device cpu
# took 97 min of wall time (metrics.csv ends at 5,824 s: 49 min of demonstration pretraining with
# short evaluations beside it, then 600 PPO updates in 48 min). One process (`pedsimkit train`)
# runs the same recipe on other environment seeds, so its policy differs. Departures from the
# paper's procedure, each marked "departure" below and listed in docs/report/report.md: the run
# starts by cloning the lookahead-unicycle expert (the paper trains from scratch on a GPU: from
# scratch, 2 CPU cores reached 0.08-0.11 success in 45 min), learning its demonstrations mirrored
# too, its preference over all 28 actions (soft labels), and the states near obstacles weighted up;
# PPO then fine-tunes at a fifth of the paper's policy learning rate; the other robots are drawn in
# the pedestrian map, the proximity penalty measures d_min between centres, and the first conv has
# stride 2 (4x cheaper). Scenes are re-sampled every 200 steps, so most training episodes start
# together as evaluation's do (the paper does not say how its training resets). Greedy success on
# 500 episodes per scenario (seed 0): 0.748 / 0.800 / 0.862 / 0.894 (random-ORCA, circular-ORCA,
# random-SFM, circular-SFM). Delete the pretrain section to train from scratch.
name: ppo_psd_mixed_base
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
  near_obstacle_weight: 4.0       # departure: a state whose robot touches an obstacle or wall weighs 4 in the actor's loss,
  near_obstacle_gap: 1.0          # L: ... falling linearly to 1 at a gap of 1 m (departure, docs/training.md)
