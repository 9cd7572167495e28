# IPPO at K with the Deep Sets extractor: every other knob of tuning/spaces/ippo.yaml searched.
policy_kwargs:
  features_extractor_class: sets
