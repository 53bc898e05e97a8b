# Experiment Y4 (docs/training.md, "Goal capture"): Y3 (configs/ppo_psd_mixed.yaml of session 19)
# with goal capture in the teacher. About half of Y3's time-outs on the random scenes are robots
# that came within 0.5 m of their goal and circled it; goal capture (the `ppo` policy's
# capture_horizon) takes, where one exists, the most probable action that reaches the goal within
# 1.5 s. The one line marked "Y4" is the difference from Y3. Measured (session 19): 28 min
# (metrics.csv ends at 1,682 s); 500 greedy episodes per scenario (seed 0): 0.814 / 0.782 / 0.928 /
# 0.932 (Y3: 0.784 / 0.788 / 0.882 / 0.960); validation (seed 12345, 200 episodes): 0.775 / 0.805 /
# 0.905 / 0.915 (Y3: 0.775 / 0.845 / 0.870 / 0.930). Not kept.
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train \
#       docs/experiments/configs/y4_goal_capture_teacher.yaml --device cpu --run-dir runs/exp_y4_goal_capture_teacher
name: exp_y4_goal_capture_teacher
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
  learning_rate: 1.0e-5           # unused: the actor is frozen in this stage's PPO phase
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 20                  # all critic-only (pretrain.critic_only_iterations): the distilled actor is the policy
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
  init_from: pedsimkit/data/ppo_psd_mixed_base.pt   # stage 1's policy L (its actor only); the pretraining starts from it
pretrain:
  expert: ppo                     # departure: L with its 0.6 s action shield labels the states
  expert_params: {checkpoint: pedsimkit/data/ppo_psd_mixed_base.pt, shield_horizon: 0.6, capture_horizon: 1.5}   # Y4: and goal capture (departure)
  transitions: 100000             # the shielded L drives first
  epochs: 4
  batch_size: 256
  learning_rate: 3.0e-5           # Y2: 3e-5 (Y: 1e-4 lost L's choices): Adam moves every weight by about this per step
  dagger_rounds: 2                # then the student drives and the shielded L labels, twice
  dagger_transitions: 100000
  dagger_epochs: 4
  critic_only_iterations: 20      # L's file holds no critic; the critic fits the returns, the actor stays
  validation_transitions: 20000   # held-out expert steps, scored after every epoch (pretrain.csv val_ columns)
  soft_label_temperature: 1.0     # departure: the shielded L's distribution as the label
  vetoed_state_weight: 10.0       # departure: a state where the shield vetoed an action weighs 10 in the actor's loss
