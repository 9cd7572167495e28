# The shipped CADTC models' regime (docs/benchmark-data/models/cadtc_lam0.5_seed0.yaml: 32
# copies, one batch-1024 update per joint episode), its noise decay scaled to a 3,000-episode
# budget (8,000 of 12,000 there, 2,000 of 3,000 here), for the message-dropout comparison of
# docs/generalisation.md.
action_noise:
  type: normal
  sigma: 0.3
  decay_episodes: 2000
  final_scale: 0.0
