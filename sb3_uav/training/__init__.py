"""Training runs: the run record (`run`), the training loop with its signals and saves (`trainer`),
checkpoints and resume (`checkpoints`), callbacks, logging and the budget."""
