# The lever distillation from planner-local: the CADTC warm start of the best recipe
# (docs/benchmark-data/messages/dropout/warm_start_hyperparams.yaml: behaviour cloning,
# then TD3+BC) with the decentralized planner as teacher, whose choices a CADTC actor can
# represent (it plans on the same joint observation); the frozen clone is the cloning
# term's reference, since the planner reads the core, not a minibatch of observations.
learning_rate: 0.001
gamma: 0.96
tau: 0.01
batch_size: 1024
buffer_size: 100000
learning_starts: 0
updates_per_episode: 1
action_noise:
  type: normal
  sigma: 0.1
  decay_episodes: 3072
  final_scale: 0.0
policy_kwargs:
  net_arch:
    pi:
    - 128
    - 128
    - 64
    qf:
    - 128
    - 128
    - 64
  features_extractor_kwargs:
    encoder_arch:
    - 128
    - 128
    gru_hidden_size: 64
imitation:
  teacher: planner-local
  episodes: 384
  gradient_steps: 3000
  bc_alpha: 2.5
  critic_warmup_episodes: 1024
  bc_reference: clone
