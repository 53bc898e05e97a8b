# orca@eth-ucy: orca parameters fitted to ETH/UCY pedestrians by `pedsimkit calibrate` (docs/realism.md):
# minimise whole-track ADE on eth + zara01 (16 evenly spaced tracks each), held out: hotel, zara02, students03.
# Use as the strategy `orca@eth-ucy` (scenario files, training configs, --behavior).
behavior: orca
params:
  time_horizon: 0.922505
  neighbor_dist: 10.783165
  max_neighbors: 1
fit:
  optimiser: optuna TPE (multivariate), first trial = defaults
  metric: ade
  trials: 25
  best_value: 0.555389
  train:
  - eth
  - zara01
  test:
  - hotel
  - zara02
  - students03
  space:
    time_horizon:
    - 0.5
    - 10.0
    - log
    neighbor_dist:
    - 1.0
    - 15.0
    - log
    max_neighbors:
    - 1.0
    - 20.0
  evaluation: 'held-out scores: docs/realism.md'
  train_tracks: 16
  workers: 3 worker processes (1, then 2 resuming) sharing one optuna journal
  realism: RealismConfig defaults (focal mode, dt 0.1 s, radius 0.25 m)
