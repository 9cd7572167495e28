"""Training runs: the run record (`run`), the training loop with its signals and saves (`trainer`),
checkpoints (`checkpoints`), what a resume does (`resume`), callbacks, logging and the budget."""
