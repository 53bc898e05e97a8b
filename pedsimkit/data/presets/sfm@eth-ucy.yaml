# sfm@eth-ucy: sfm parameters fitted to ETH/UCY pedestrians by `pedsimkit calibrate` (docs/realism.md):
# minimise whole-track ADE on eth + zara01 (16 evenly spaced tracks each), held out: hotel, zara02, students03.
# Use as the strategy `sfm@eth-ucy` (scenario files, training configs, --behavior).
behavior: sfm
params:
  relaxation_time: 0.515267
  social_factor: 0.92868
  lambda_importance: 6.281181
  gamma: 0.125749
fit:
  optimiser: optuna TPE (multivariate), first trial = defaults
  metric: ade
  trials: 31
  best_value: 0.527139
  train:
  - eth
  - zara01
  test:
  - hotel
  - zara02
  - students03
  space:
    relaxation_time:
    - 0.125
    - 2.0
    - log
    social_factor:
    - 0.0
    - 8.4
    lambda_importance:
    - 0.0
    - 8.0
    gamma:
    - 0.0875
    - 1.4
    - log
  evaluation: 'held-out scores: docs/realism.md'
  train_tracks: 16
  workers: 4 worker processes (2 + 2 resuming) sharing one optuna journal
  realism: RealismConfig defaults (focal mode, dt 0.1 s, radius 0.25 m)
