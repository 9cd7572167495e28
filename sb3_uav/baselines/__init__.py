"""The non-learning policies: the heuristics (random, greedy, auction), the centralized planner and
its decentralized variant (`local_planner`)."""
