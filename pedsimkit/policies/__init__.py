"""Robot policies: classical baselines and the map-based PPO policy, each a plug-in."""
