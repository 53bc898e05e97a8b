# PPO-PSD, the shipped policy (pedsimkit/data/ppo_psd_mixed.pt): stage 2 of a two-stage recipe,
# experiment Y3 of docs/training.md. Stage 1 (configs/ppo_psd_mixed_base.yaml, 97 min) trains L:
# cloning and DAgger of the lookahead-unicycle expert, then 600 PPO updates. This stage distils
# L *with its 0.6 s action shield* (the `ppo` policy as the teacher) back into L's network, so the
# policy needs no shield at inference: the shielded L drives, then the student drives twice while
# the shielded L labels (DAgger), soft labels, the states where the shield vetoed an action
# weighted 10x; then 20 critic-only updates fit a critic to the frozen actor. On this project's
# 2-core CPU,
#   torchrun --standalone --nproc_per_node=2 -m pedsimkit.cli.main train configs/ppo_psd_mixed.yaml --device cpu
# took 31 min of wall time (metrics.csv ends at 1,859 s, with evaluations beside it; its first run,
# experiment Y3, took 1,718 s and wrote the same weights, bit for bit).
# Both stages together: 97 + 31 = 128 min, within the 2.5 h of issue 12. To train stage 2 on a
# stage 1 of your own, point runner.init_from and pretrain.expert_params.checkpoint at its
# policy.pt (`pedsimkit train ... --set runner.init_from=P --set pretrain.expert_params.checkpoint=P`).
# Departures from the paper's procedure are stage 1's plus the three marked "departure" below
# (docs/report/report.md lists them). Greedy success on 500 episodes per
# scenario (seed 0): 0.784 / 0.788 / 0.882 / 0.960 (random-ORCA, circular-ORCA, random-SFM,
# circular-SFM); stage 1 alone: 0.748 / 0.800 / 0.862 / 0.894.
name: ppo_psd_mixed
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
  expert_params: {checkpoint: pedsimkit/data/ppo_psd_mixed_base.pt, shield_horizon: 0.6}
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
