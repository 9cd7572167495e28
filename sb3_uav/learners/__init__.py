"""Building a model: the learner registry, `make_model` (`factory`), hyperparameter checks, the
fast update paths, and model files (`model_files`, `model_zip`)."""
