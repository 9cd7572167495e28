"""The leaner training path (sb3_uav.learners.fast_updates, the GRU's written-out gradient, the
batched
exploration noise) gives SB3's numbers: bit for bit for its default levers, within rounding
(stated below) for the levers that are off by default."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from sb3_uav.envs import UAVAoIConfig
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise, VectorizedActionNoise
from torch import nn

from sb3_uav.cadtc import MaskedBiGRU
from sb3_uav.learners import factory as learners
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.fast_updates import (
    EXACT_LEVERS,
    ROUNDING_LEVERS,
    FastDDPG,
    FastTD3,
    fast_algorithm,
    sample_replay,
)
from sb3_uav.noise import ActionNoiseSpec, BatchedActionNoise

SMALL = UAVAoIConfig(num_uavs=3, num_sensors=4, episode_length=5)
# Small networks, the tuned learners' settings otherwise: a few gradient steps per train call.
SETTINGS = {
    "buffer_size": 2_000,
    "learning_starts": 60,
    "batch_size": 32,
    "updates_per_episode": 2,
    "action_noise": {"type": "normal", "sigma": 0.3, "decay_episodes": 20},
}
ARCH = {"net_arch": {"pi": [32, 16], "qf": [32, 16]}}
CADTC_ARCH = {**ARCH, "features_extractor_kwargs": {"encoder_arch": [16], "gru_hidden_size": 8}}
ROUNDING_RTOL = 1e-5
"""Relative tolerance of the rounding levers (fused Adam, a lerp Polyak update) after a few
gradient steps: each step differs from SB3's in the last bits only."""


def reference_gru_forward(self: MaskedBiGRU, inputs: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """MaskedBiGRU.forward as it was before its gradient was written out (commit 0c91005),
    differentiated by autograd."""
    gates = 3 * self.hidden_size
    projected = nn.functional.linear(inputs, self.weight_ih, self.bias_ih).transpose(0, 1)
    forward_in, backward_in = projected.split(gates, dim=-1)
    step_inputs = th.stack((forward_in, backward_in.flip(0)), dim=1).unbind(0)
    step_mask = mask.transpose(0, 1).unsqueeze(-1)
    step_keeps = th.stack((step_mask, step_mask.flip(0)), dim=1).unbind(0)
    two_gates = 2 * self.hidden_size
    hidden: th.Tensor | None = None
    for from_input, keep in zip(step_inputs, step_keeps, strict=True):
        if hidden is None:
            from_hidden: th.Tensor = self.bias_hh
        else:
            from_hidden = th.baddbmm(self.bias_hh, hidden, self.weight_hh)
        reset, update = th.sigmoid(
            from_input[..., :two_gates] + from_hidden[..., :two_gates]
        ).chunk(2, dim=-1)
        candidate = th.tanh(from_input[..., two_gates:] + reset * from_hidden[..., two_gates:])
        weight = keep * (1.0 - update)
        hidden = candidate * weight if hidden is None else th.lerp(hidden, candidate, weight)
    assert hidden is not None
    return th.cat((hidden[0], hidden[1]), dim=-1)


@pytest.mark.parametrize(
    ("batch", "steps", "size", "hidden"), [(64, 3, 16, 8), (7, 1, 5, 4), (33, 4, 12, 6)]
)
def test_the_gru_gradient_is_autograds_bit_for_bit(batch, steps, size, hidden):
    th.manual_seed(batch)
    gru = MaskedBiGRU(size, hidden)
    inputs = th.randn(batch, steps, size, requires_grad=True)
    mask = (th.rand(batch, steps) > 0.3).float()
    mask[:, 0] = 1.0
    upstream = th.randn(batch, 2 * hidden)
    results = []
    for forward in (MaskedBiGRU.forward, reference_gru_forward, MaskedBiGRU.autograd_forward):
        gru.zero_grad()
        inputs.grad = None
        output = forward(gru, inputs, mask)
        output.backward(upstream)
        grads = [p.grad for p in gru.parameters()] + [inputs.grad]
        results.append((output.detach(), [None if g is None else g.clone() for g in grads]))
    with th.no_grad():
        no_grad_output = gru(inputs, mask)
    (output, grads), *references = results
    assert th.equal(output, no_grad_output)
    for reference_output, reference_grads in references:
        assert th.equal(output, reference_output)
        for grad, reference in zip(grads, reference_grads, strict=True):
            assert (grad is None and reference is None) or th.equal(grad, reference)


def test_the_batched_noise_draws_sb3s_stream():
    bases = [
        ActionNoiseSpec("normal", 0.3, decay_episodes=4).build((2,), 2, 5),
        NormalActionNoise(np.zeros(2), np.full(2, 0.2)),
        NormalActionNoise(np.zeros((3, 2)), np.full((3, 2), 0.2), dtype=np.float64),
        # Not Gaussian: drawn slot by slot, as SB3 does.
        ActionNoiseSpec("ornstein_uhlenbeck", 0.3, decay_episodes=4).build((2,), 2, 5),
    ]
    for base in bases:
        per_slot = VectorizedActionNoise(base, 6)
        batched = BatchedActionNoise.from_vectorized(VectorizedActionNoise(base, 6))
        draws = []
        for noise in (per_slot, batched):
            np.random.seed(1)  # noqa: NPY002 (SB3's noises draw from the global generator)
            values = []
            for call in range(14):
                values.append(noise())
                if call == 6:
                    noise.reset([1, 4])
            draws.append((values, np.random.rand()))  # noqa: NPY002
        (expected, expected_next), (values, next_value) = draws
        assert next_value == expected_next  # the generator is left where SB3 leaves it
        for value, reference in zip(values, expected, strict=True):
            assert value.dtype == reference.dtype and np.array_equal(value, reference)


def test_replay_sampling_is_sb3s():
    rng = np.random.default_rng(0)
    box = pytest.importorskip("gymnasium").spaces.Box
    # 40 transitions of 4 slots: 10 rows, full (wrapped around) after 10 adds.
    buffer = ReplayBuffer(40, box(-1, 1, (5,), np.float32), box(-1, 1, (2,), np.float32), n_envs=4)
    for adds in (3, 10):
        for _ in range(adds):
            buffer.add(
                rng.random((4, 5), dtype=np.float32),
                rng.random((4, 5), dtype=np.float32),
                rng.random((4, 2), dtype=np.float32),
                rng.random(4, dtype=np.float32),
                rng.random(4) > 0.7,
                [{"TimeLimit.truncated": bool(rng.random() > 0.5)} for _ in range(4)],
            )
        np.random.seed(3)  # noqa: NPY002 (SB3 samples from the global generator)
        expected = buffer.sample(16)
        state = np.random.get_state()  # noqa: NPY002
        np.random.seed(3)  # noqa: NPY002
        sample = sample_replay(buffer, 16, th.device("cpu"))
        assert sample is not None
        assert np.array_equal(np.random.get_state()[1], state[1])  # noqa: NPY002
        for name in ("observations", "actions", "next_observations", "dones", "rewards"):
            assert th.equal(getattr(sample, name), getattr(expected, name)), name
    assert buffer.full


def trained(name: str, policy_kwargs: dict, stock: bool, episodes: int = 40, levers=None):
    """``name`` trained for ``episodes`` episodes on SMALL from seed 0, and the losses of each
    train call: with the fast path (``levers``: its default) or with SB3's stock class and the
    GRU of commit 0c91005."""
    if stock:
        # make_model as it was: SB3's class itself.
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(learners, "fast_algorithm", lambda algorithm: algorithm)
            model = make_model(
                name, config=SMALL, n_envs=2, seed=0, policy_kwargs=policy_kwargs, **SETTINGS
            )
        assert type(model) in (DDPG, TD3)
    else:
        model = make_model(
            name, config=SMALL, n_envs=2, seed=0, policy_kwargs=policy_kwargs, **SETTINGS
        )
        assert type(model) in (FastDDPG, FastTD3)
        if levers is not None:
            model.levers = levers
    logger = configure(None, [])
    record = logger.record
    losses: list[tuple[str, float]] = []

    def capture(key, value, exclude=None):
        if key in ("train/critic_loss", "train/actor_loss"):
            losses.append((key, value))
        record(key, value, exclude)

    logger.record = capture
    model.set_logger(logger)
    original = MaskedBiGRU.forward
    if stock:
        MaskedBiGRU.forward = reference_gru_forward
    try:
        model.learn(episodes * SMALL.episode_length * SMALL.num_uavs)
    finally:
        MaskedBiGRU.forward = original
    return model, losses


def state_of(model) -> dict:
    return {
        "parameters": [p.detach().clone() for p in model.policy.parameters()],
        "optimizers": [
            [v.clone() for state in opt.state.values() for v in state.values()]
            for opt in (model.actor.optimizer, model.critic.optimizer)
        ],
        "numpy": np.random.get_state()[1].copy(),  # noqa: NPY002
        "torch": th.get_rng_state().clone(),
        "updates": model._n_updates,
    }


@pytest.mark.parametrize(
    ("name", "policy_kwargs"),
    [("cadtc", CADTC_ARCH), ("ddpg", ARCH), ("td3", ARCH)],
)
def test_the_fast_path_trains_sb3s_run_bit_for_bit(name, policy_kwargs):
    # Same seed, same run: every loss, parameter, Adam moment and both generators' states
    # are SB3's exactly (losses compared with ==, tensors with torch.equal).
    fast, fast_losses = trained(name, policy_kwargs, stock=False)
    fast_state = state_of(fast)
    stock, stock_losses = trained(name, policy_kwargs, stock=True)
    stock_state = state_of(stock)
    assert isinstance(fast.action_noise, BatchedActionNoise)
    assert fast_state["updates"] == stock_state["updates"] > 8
    assert len(fast_losses) > 8
    assert fast_losses == stock_losses
    for key in ("parameters", "optimizers"):
        pairs = zip(fast_state[key], stock_state[key], strict=True)
        assert all(
            (th.equal(a, b) if key == "parameters" else all(map(th.equal, a, b))) for a, b in pairs
        )
    assert np.array_equal(fast_state["numpy"], stock_state["numpy"])
    assert th.equal(fast_state["torch"], stock_state["torch"])


@pytest.mark.parametrize("lever", sorted(ROUNDING_LEVERS))
def test_the_rounding_levers_stay_within_rounding(lever):
    fast, fast_losses = trained(
        "cadtc", CADTC_ARCH, stock=False, episodes=16, levers=EXACT_LEVERS | {lever}
    )
    stock, stock_losses = trained("cadtc", CADTC_ARCH, stock=True, episodes=16)
    assert fast._n_updates == stock._n_updates > 4
    for (key, value), (reference_key, reference) in zip(fast_losses, stock_losses, strict=True):
        assert key == reference_key
        assert value == pytest.approx(reference, rel=ROUNDING_RTOL)
    for a, b in zip(fast.policy.parameters(), stock.policy.parameters(), strict=True):
        th.testing.assert_close(a, b, rtol=ROUNDING_RTOL, atol=ROUNDING_RTOL * b.abs().max().item())


def test_a_fast_model_saves_what_sb3_loads(tmp_path):
    model = make_model(
        "cadtc", config=SMALL, n_envs=2, seed=0, policy_kwargs=CADTC_ARCH, **SETTINGS
    )
    assert type(model) is FastDDPG and fast_algorithm(TD3) is FastTD3
    model.learn(200)
    model.save(tmp_path / "m.zip")
    observations = np.random.default_rng(0).uniform(0, 1, (4, *model.observation_space.shape))
    observations = observations.astype(np.float32)
    expected = model.predict(observations, deterministic=True)[0]
    for algorithm in (DDPG, FastDDPG):
        loaded = algorithm.load(tmp_path / "m.zip")
        assert np.array_equal(loaded.predict(observations, deterministic=True)[0], expected)
