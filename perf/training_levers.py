"""Each lever of sb3_uav.learners.fast_updates on the tuned CADTC and DDPG, and the matrix-product
floor.

One model per learner (its tuned hyperparameters, 32 env copies, difference rewards, seed 0)
is trained one joint episode, then train calls of ``--steps`` gradient steps alternate, in a
new random order each round, between:

- SB3's ``TD3.train`` with the GRU differentiated by autograd (the baseline's update);
- the fast path with all its exact levers (the default);
- the fast path without one lever at a time (its gain: the time without it over the time
  with all), and with each rounding lever added;
- the matrix products of one gradient step alone (recorded with hooks during a fast step:
  every linear layer's forward, input and weight gradients as the step computes them, the
  GRU's input projection and recurrent products), timed on random matrices of those shapes:
  the floor no lever that keeps the numbers can go below.

Collection: ``_sample_action`` for all slots (the actor's inference and the exploration
noise), with and without inference mode and the batched noise. Times are CPU-seconds
(``time.process_time``) at one torch thread; each figure is the median over ``--rounds`` of
its time over the reference's in the same round, robust to the machine's load drifting.

Run: ``python perf/training_levers.py [--learners cadtc ddpg] [--rounds 15] [--steps 8]
[--json out.json]`` (``perf/training_cpu.py --levers`` runs it too).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch as th
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3 import TD3
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import VectorizedActionNoise

import sb3_uav.learners.fast_updates as fast
from sb3_uav.cadtc.policies import MaskedBiGRU
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.registry import load_hyperparams

COPIES = 32
REFERENCE = "SB3 TD3.train, autograd GRU"
FAST = "all exact levers"
FLOOR = "matrix products alone"
COLLECTION_REFERENCE = "SB3 (no_grad, per-slot noise)"
COLLECTION_FAST = "inference_mode, batched noise"


@contextlib.contextmanager
def gru_backward(autograd: bool) -> Iterator[None]:
    """The GRU's written-out gradient, or autograd's over the same forward."""
    forward = MaskedBiGRU.forward
    if autograd:
        MaskedBiGRU.forward = MaskedBiGRU.autograd_forward  # type: ignore[method-assign]
    try:
        yield
    finally:
        MaskedBiGRU.forward = forward  # type: ignore[method-assign]


def matrix_products(model: Any, batch_size: int) -> list[tuple[str, tuple[int, ...]]]:
    """The matrix products of one fast gradient step: ``(kind, shape)`` in their order."""
    products: list[tuple[str, tuple[int, ...]]] = []
    weight_grads = [True]

    def linear(module: th.nn.Linear, inputs: tuple[th.Tensor, ...], output: th.Tensor) -> None:
        x = inputs[0]
        rows, k, n = x.numel() // x.shape[-1], module.in_features, module.out_features
        products.append(("linear", (rows, k, n)))
        if th.is_grad_enabled() and output.requires_grad:
            if x.requires_grad:
                products.append(("input grad", (rows, n, k)))
            if weight_grads[0] and module.weight.requires_grad:
                products.append(("weight grad", (n, rows, k)))

    def gru(module: MaskedBiGRU, inputs: tuple[th.Tensor, ...], output: th.Tensor) -> None:
        x = inputs[0]
        batch, steps, size = x.shape
        hidden = module.hidden_size
        grad = th.is_grad_enabled() and output.requires_grad
        products.append(("linear", (batch * steps, size, 6 * hidden)))
        products.extend([("recurrent", (batch, hidden, 3 * hidden))] * (steps - 1))
        if grad:
            if x.requires_grad:
                products.append(("input grad", (batch * steps, 6 * hidden, size)))
            products.append(("weight grad", (6 * hidden, batch * steps, size)))
            products.extend([("recurrent grads", (batch, hidden, 3 * hidden))] * (steps - 1))

    hooks = []
    for network in (model.actor, model.actor_target, model.critic, model.critic_target):
        for module in network.modules():
            if isinstance(module, th.nn.Linear):
                hooks.append(module.register_forward_hook(linear))
            elif isinstance(module, MaskedBiGRU):
                hooks.append(module.register_forward_hook(gru))
    q1_forward = model.critic.q1_forward

    def actor_loss_critic(*args: Any, **kwargs: Any) -> Any:
        # The fast path's actor backward computes no critic weight gradient.
        weight_grads[0] = False
        try:
            return q1_forward(*args, **kwargs)
        finally:
            weight_grads[0] = True

    model.critic.q1_forward = actor_loss_critic
    try:
        model.train(1, batch_size)
    finally:
        del model.critic.q1_forward
        for hook in hooks:
            hook.remove()
    return products


def replay_products(products: list[tuple[str, tuple[int, ...]]]) -> Callable[[], None]:
    """A function running those products once on random matrices of their shapes."""
    calls: list[Callable[[], th.Tensor]] = []
    for kind, shape in products:
        if kind in ("linear", "input grad", "weight grad"):
            rows, k, n = shape
            a, w, bias = th.randn(rows, k), th.randn(n, k), th.randn(n)
            calls.append(lambda a=a, w=w, bias=bias: th.addmm(bias, a, w.t()))
        else:
            batch, hidden, gates = shape
            h, w = th.randn(2, batch, hidden), th.randn(2, hidden, gates)
            bias = th.randn(2, 1, gates)
            if kind == "recurrent":
                calls.append(lambda h=h, w=w, bias=bias: th.baddbmm(bias, h, w))
            else:  # the hidden state's and the recurrent weights' gradients
                g = th.randn(2, batch, gates)
                calls.append(lambda g=g, w=w: g.bmm(w.transpose(1, 2)))
                calls.append(lambda g=g, h=h: h.transpose(1, 2).bmm(g))

    def run() -> None:
        for call in calls:
            call()

    return run


def alternate(
    variants: dict[str, Callable[[], None]], rounds: int, calls: int, reference: str
) -> tuple[dict[str, float], dict[str, float]]:
    """Each variant's median ms per call, and the median over rounds of its time over the
    reference's in the same round. Each round runs the variants in a new random order."""
    order = list(variants)
    shuffle = random.Random(0).shuffle
    for name in order:
        variants[name]()  # warm-up
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(rounds):
        shuffle(order)
        for name in order:
            start = time.process_time()
            variants[name]()
            times[name].append((time.process_time() - start) / calls * 1e3)
    ms = {name: statistics.median(values) for name, values in times.items()}
    ratio = {
        name: statistics.median(a / b for a, b in zip(values, times[reference], strict=True))
        for name, values in times.items()
    }
    return ms, ratio


def measure(algo: str, rounds: int, steps: int) -> dict[str, Any]:
    """ms per gradient step and per collection step of each variant."""
    th.set_num_threads(1)
    config = UAVAoIConfig(reward_mode="difference")
    model: Any = make_model(
        algo, config=config, n_envs=COPIES, seed=0, hyperparams=load_hyperparams("tuned", algo)
    )
    model.set_logger(configure(None, []))
    model.learn(model.env.num_envs * config.episode_length)  # one joint episode
    exact = fast.EXACT_LEVERS

    def default_adam() -> None:
        # torch's default (the single-tensor loop on CPU); the fast path picks its own.
        for optimizer in (model.actor.optimizer, model.critic.optimizer):
            for group in optimizer.param_groups:
                group["foreach"], group["fused"] = None, None

    def fast_train(levers: frozenset[str], autograd_gru: bool = False) -> Callable[[], None]:
        def run() -> None:
            default_adam()
            model.levers = levers
            with gru_backward(autograd_gru):
                model.train(steps, model.batch_size)
            model.levers = exact

        return run

    def stock() -> None:
        default_adam()
        with gru_backward(True):
            TD3.train(model, steps, model.batch_size)

    floor = replay_products(matrix_products(model, model.batch_size))

    def products() -> None:
        for _ in range(steps):
            floor()

    variants: dict[str, Callable[[], None]] = {REFERENCE: stock, FAST: fast_train(exact)}
    for lever in sorted(exact - {"inference_mode", "batched_noise"}):
        variants[f"without {lever}"] = fast_train(exact - {lever})
    if algo.startswith("cadtc"):
        variants["without gru_backward"] = fast_train(exact, autograd_gru=True)
    for lever in sorted(fast.ROUNDING_LEVERS):
        variants[f"with {lever} (rounding)"] = fast_train(exact | {lever})
    variants[FLOOR] = products
    train_ms, train_ratio = alternate(variants, rounds, steps, FAST)

    # Collection: the actions of all slots, as SB3's collection asks for them.
    batched = model.action_noise
    per_slot = VectorizedActionNoise.__new__(VectorizedActionNoise)
    per_slot.n_envs, per_slot.base_noise = batched.n_envs, batched.base_noise
    per_slot._noises = batched.noises

    def collect(inference: bool, noise: Any) -> Callable[[], None]:
        levers = exact if inference else exact - {"inference_mode"}

        def run() -> None:
            model.levers = levers
            for _ in range(20):
                model._sample_action(0, noise, model.n_envs)
            model.levers = exact

        return run

    collection = {
        COLLECTION_REFERENCE: collect(False, per_slot),
        COLLECTION_FAST: collect(True, batched),
        "without inference_mode": collect(False, batched),
        "without batched_noise": collect(True, per_slot),
    }
    state = np.random.get_state()  # noqa: NPY002
    collect_ms, collect_ratio = alternate(collection, rounds, 20, COLLECTION_FAST)
    np.random.set_state(state)  # noqa: NPY002
    return {
        "train_ms_per_step": train_ms,
        "train_time_over_all_levers": train_ratio,
        "collection_ms_per_vector_step": collect_ms,
        "collection_time_over_all_levers": collect_ratio,
    }


def print_levers(algo: str, figures: dict[str, Any]) -> None:
    """Each variant's time; a lever's gain: the time without it over the time with all (for a
    rounding lever: the time of all exact levers over the time with it added)."""
    for kind, unit, reference in (
        ("train", "ms per gradient step", REFERENCE),
        ("collection", "ms per vector step (actions of all slots)", COLLECTION_REFERENCE),
    ):
        ms = figures["train_ms_per_step" if kind == "train" else "collection_ms_per_vector_step"]
        ratio = figures[f"{kind}_time_over_all_levers"]
        print(f"\n{algo} {kind} levers: {unit}, medians over rounds")
        print(f"{'variant':<40}{'ms':>9}{'SB3 / this':>12}{'gain':>8}")
        for name, value in ms.items():
            gain = ""
            if name.startswith("without"):
                gain = f"{ratio[name]:8.3f}"
            elif name.startswith("with "):
                gain = f"{1 / ratio[name]:8.3f}"
            print(f"{name:<40}{value:>9.3f}{ratio[reference] / ratio[name]:>12.3f}{gain}")
    if "train_ms_per_step" in figures:
        ratio = figures["train_time_over_all_levers"]
        print(
            f"matrix products: {ratio[FLOOR]:.0%} of a fast gradient step; with nothing but them "
            f"a step would take 1/{ratio[REFERENCE] / ratio[FLOOR]:.2f} of SB3's"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learners", nargs="+", default=["cadtc", "ddpg"])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--steps", type=int, default=8, help="gradient steps per timing")
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    figures = {algo: measure(algo, args.rounds, args.steps) for algo in args.learners}
    print(f"torch {th.__version__}, {th.get_num_threads()} thread")
    for algo, values in figures.items():
        print_levers(algo, values)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
