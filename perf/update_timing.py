"""What the update benchmarks share: MAC counting and timing of SB3 gradient steps."""

from __future__ import annotations

import time

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

from sb3_uav.cadtc import MaskedBiGRU

BATCH_SIZE = 1024


def count_update_macs(model: BaseAlgorithm, gradient_steps: int = 1) -> int:
    """Multiply-accumulates of one gradient step, counted with hooks during real ones.

    Linear layers and the CADTC bi-GRU are counted; a module run with gradients enabled counts
    three times (forward, input and weight gradients), one under ``no_grad`` (targets) once.
    The count is averaged over ``gradient_steps`` steps, so a ``policy_delay`` of 2 counts
    its actor update once per two steps when ``gradient_steps=2``.
    """
    total = 0

    def passes() -> int:
        return 3 if th.is_grad_enabled() else 1

    def linear_hook(module: nn.Linear, inputs, output) -> None:
        nonlocal total
        rows = inputs[0].numel() // module.in_features
        total += rows * module.in_features * module.out_features * passes()

    def gru_hook(module: MaskedBiGRU, inputs, output) -> None:
        nonlocal total
        batch, steps, features = inputs[0].shape
        hidden = module.hidden_size
        per_row = steps * features * 6 * hidden + steps * 2 * hidden * 3 * hidden
        total += batch * per_row * passes()

    handles = []
    for module in model.policy.modules():
        if isinstance(module, nn.Linear):
            handles.append(module.register_forward_hook(linear_hook))
        elif isinstance(module, MaskedBiGRU):
            handles.append(module.register_forward_hook(gru_hook))
    model.train(gradient_steps=gradient_steps, batch_size=BATCH_SIZE)
    for handle in handles:
        handle.remove()
    return total // gradient_steps


def time_steps(model: BaseAlgorithm, steps: int) -> float:
    """Seconds per gradient step over ``steps`` steps at batch ``BATCH_SIZE``."""
    start = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=BATCH_SIZE)
    return (time.perf_counter() - start) / steps
