"""CADTC (paper section III-C) as SB3 TD3/DDPG policies.

The actor reads each agent's *joint* observation (sb3_uav.envs.uav_aoi.joint_observation): its own
local observation ``o_n`` and the local observations of its M nearest neighbours with a
validity mask. Its features extractor has the paper's three modules:

1. message encoder ``e``: one MLP applied, with the same weights, to ``o_n`` and to every
   neighbour's ``o_j``, so ``m_j = e(o_j)`` is exactly the message agent j would send;
2. information extraction ``g``: a one-layer bi-directional GRU over the sequence
   ``[m_n, m_{j_1}, ..., m_{j_M}]``; the integrated message is the concatenation of both
   directions' final hidden states. Masked (missing) neighbours carry the hidden state through
   unchanged, so they have no influence at all;
3. output ``concat(integrated, m_n)`` (the skip connection) or only the integrated message
   (CADTC-noSC), fed to the policy MLP and a tanh.

The critic is the paper's decentralized ``Q(o_n, a_n)``: its own extractor keeps only the local
part of the joint observation. With ``critic_observation="joint"`` it reads the whole joint
observation instead (``Q(o_n, o_neighbours, a_n)``): training-time information only, the actor
stays decentralized. With ``critic_observation="state"`` the observations end with the global
state (``sb3_uav.vec_env.JointView(with_state=True)``): the actor's extractor reads the joint
observation before it, the critic ``Q(o_n, s, a_n)`` the local observation and the state.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy, ContinuousCritic
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    FlattenExtractor,
    create_mlp,
)
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.td3.policies import TD3Policy
from torch import nn
from torch.autograd.function import once_differentiable

from sb3_uav.cadtc.critics import LayerNormCritic
from sb3_uav.cadtc.set_encoder import ObservationSetEncoder
from sb3_uav.envs.observation import OWN_FEATURES, SENSOR_FEATURES, UAV_FEATURES
from sb3_uav.envs.uav_aoi.joint_observation import JointObservationLayout
from sb3_uav.envs.validation import check_int
from sb3_uav.global_state import (
    LocalAndStateExtractor,
    ObservationPrefixExtractor,
    check_critic_observation,
    prefix_space,
)

DEFAULT_NUM_NEIGHBOURS = 2
DEFAULT_NET_ARCH = {"pi": [128, 128, 64], "qf": [128, 128, 64]}
CRITIC_OBSERVATIONS = ("local", "joint", "state")


def joint_layout_of(observation_space: spaces.Space, num_neighbours: int) -> JointObservationLayout:
    """The joint-observation layout of a flat Box space, with a clear error otherwise."""
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(
            "CADTC needs a flat Box joint observation (use make_cadtc_vec_env), got "
            f"{observation_space}"
        )
    return JointObservationLayout.from_observation_size(observation_space.shape[0], num_neighbours)


class MaskedBiGRU(nn.Module):
    """One-layer bi-directional GRU that skips masked steps, unrolled over a short sequence.

    Same equations and gate order (r, z, n) as ``torch.nn.GRU``; both directions' input
    projections for all steps are one matrix product and the recurrent products of the two
    directions one batched product per step, which on short sequences (M + 1 = 3 messages) is
    several times faster than ``nn.GRU`` on CPU. A step whose mask is 0 leaves the hidden state
    unchanged, so a missing neighbour cannot affect the result.

    Its gradient is written out (:class:`_MaskedBiGRUSteps`): the same operations autograd runs
    on :meth:`autograd_forward`, in the same order, so forward and backward give the same
    numbers bit for bit, without autograd's per-step slices, chunks and stacks (each of which
    back-propagates through a zero-filled copy) or its graph of some 60 nodes.

    :param input_size: message size.
    :param hidden_size: hidden units per direction.
    """

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        gates = 3 * hidden_size
        # Rows [0, 3H) belong to the forward direction, [3H, 6H) to the backward one.
        self.weight_ih = nn.Parameter(th.empty(2 * gates, input_size))
        self.bias_ih = nn.Parameter(th.empty(2 * gates))
        self.weight_hh = nn.Parameter(th.empty(2, hidden_size, gates))
        self.bias_hh = nn.Parameter(th.empty(2, 1, gates))
        bound = hidden_size**-0.5
        for parameter in self.parameters():
            nn.init.uniform_(parameter, -bound, bound)

    def forward(self, inputs: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """:param inputs: ``(batch, T, input_size)``; :param mask: ``(batch, T)`` in {0, 1}.

        :return: ``(batch, 2 * hidden_size)``: final forward state, then final backward state.
        """
        if th.is_grad_enabled() and mask.requires_grad:
            return self.autograd_forward(inputs, mask)  # a gradient of the mask: autograd's
        projected = nn.functional.linear(inputs, self.weight_ih, self.bias_ih)
        step_keeps = _step_keeps(mask)
        if th.is_grad_enabled() and (
            projected.requires_grad or self.weight_hh.requires_grad or self.bias_hh.requires_grad
        ):
            output = _MaskedBiGRUSteps.apply(projected, step_keeps, self.weight_hh, self.bias_hh)
            assert isinstance(output, th.Tensor)
            return output
        hidden = _run_steps(_step_inputs(projected), step_keeps, self.weight_hh, self.bias_hh)
        return th.cat((hidden[0], hidden[1]), dim=-1)

    def autograd_forward(self, inputs: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """:meth:`forward` differentiated by autograd, op by op: the reference of its
        written-out gradient (tests, ``perf/training_cpu.py``)."""
        projected = nn.functional.linear(inputs, self.weight_ih, self.bias_ih)
        step_inputs = _step_inputs(projected)
        hidden = _run_steps(step_inputs, _step_keeps(mask), self.weight_hh, self.bias_hh)
        return th.cat((hidden[0], hidden[1]), dim=-1)

    def load_from_gru(self, gru: nn.GRU) -> None:
        """Copy the weights of a one-layer bidirectional ``nn.GRU`` (for checks and porting)."""
        if not (gru.bidirectional and gru.num_layers == 1 and gru.batch_first):
            raise ValueError("expected a one-layer, batch_first, bidirectional nn.GRU")

        def both(name: str) -> tuple[th.Tensor, th.Tensor]:
            """The forward and backward directions' parameter ``name``."""
            return gru.get_parameter(f"{name}_l0"), gru.get_parameter(f"{name}_l0_reverse")

        with th.no_grad():
            self.weight_ih.copy_(th.cat(both("weight_ih")))
            self.bias_ih.copy_(th.cat(both("bias_ih")))
            forward_hh, backward_hh = both("weight_hh")
            self.weight_hh.copy_(th.stack((forward_hh.T, backward_hh.T)))
            self.bias_hh.copy_(th.stack(both("bias_hh")).unsqueeze(1))


def _step_inputs(projected: th.Tensor) -> th.Tensor:
    """``(T, 2, batch, 3H)``: step t's input projections of the forward direction (message t)
    and of the backward one (message T - 1 - t), built once, step-major: per-step indexing of
    a batch-major tensor would back-propagate through a zero-filled copy at every step."""
    forward_in, backward_in = projected.transpose(0, 1).split(projected.shape[-1] // 2, dim=-1)
    return th.stack((forward_in, backward_in.flip(0)), dim=1)


def _step_keeps(mask: th.Tensor) -> th.Tensor:
    """``(T, 2, batch, 1)``: the mask in each direction's step order."""
    step_mask = mask.transpose(0, 1).unsqueeze(-1)
    return th.stack((step_mask, step_mask.flip(0)), dim=1)


def _gru_step(
    step_input: th.Tensor,
    keep: th.Tensor,
    hidden: th.Tensor | None,
    weight_hh: th.Tensor,
    bias_hh: th.Tensor,
) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
    """One step of both directions: ``(new hidden, recurrent part, r|z, candidate, weight)``.

    The first step starts from h = 0: its recurrent product is the bias alone. r and z come
    from one sigmoid; h' = (1 - z) n + z h is one lerp that also applies the mask (keep = 0
    leaves h unchanged): fewer passes over memory per step.
    """
    two_gates = 2 * weight_hh.shape[1]
    from_hidden = bias_hh if hidden is None else th.baddbmm(bias_hh, hidden, weight_hh)
    reset_update = th.sigmoid(step_input[..., :two_gates] + from_hidden[..., :two_gates])
    reset, update = reset_update.chunk(2, dim=-1)
    candidate = th.tanh(step_input[..., two_gates:] + reset * from_hidden[..., two_gates:])
    weight = keep * (1.0 - update)
    new = candidate * weight if hidden is None else th.lerp(hidden, candidate, weight)
    return new, from_hidden, reset_update, candidate, weight


def _run_steps(
    step_inputs: th.Tensor, step_keeps: th.Tensor, weight_hh: th.Tensor, bias_hh: th.Tensor
) -> th.Tensor:
    """The final hidden states ``(2, batch, H)`` of both directions."""
    hidden: th.Tensor | None = None
    for step_input, keep in zip(step_inputs.unbind(0), step_keeps.unbind(0), strict=True):
        hidden = _gru_step(step_input, keep, hidden, weight_hh, bias_hh)[0]
    assert hidden is not None  # the sequence has at least one step (the own message)
    return hidden


class _MaskedBiGRUSteps(th.autograd.Function):
    """The recurrence of :class:`MaskedBiGRU` with its gradient written out.

    Inputs: the input projections ``(batch, T, 6H)``, the step masks ``(T, 2, batch, 1)``,
    ``weight_hh`` and ``bias_hh``; output: ``(batch, 2H)``. The backward runs, step by step in
    reverse, the formulas of autograd's nodes for the forward's operations (lerp, mul, rsub,
    tanh, sigmoid, baddbmm, with the broadcast bias summed over the batch) and sums the
    gradients of a tensor used twice in the order autograd does, so it gives the same bits.
    """

    @staticmethod
    def forward(
        ctx: Any,
        projected: th.Tensor,
        step_keeps: th.Tensor,
        weight_hh: th.Tensor,
        bias_hh: th.Tensor,
    ) -> th.Tensor:
        saved: list[th.Tensor] = []
        hidden: th.Tensor | None = None
        for step_input, keep in zip(
            _step_inputs(projected).unbind(0), step_keeps.unbind(0), strict=True
        ):
            new, from_hidden, reset_update, candidate, weight = _gru_step(
                step_input, keep, hidden, weight_hh, bias_hh
            )
            # The first step's hidden state is zero: saved as an empty placeholder.
            previous = hidden if hidden is not None else weight_hh.new_empty(0)
            saved += [previous, from_hidden, reset_update, candidate, weight]
            hidden = new
        assert hidden is not None
        ctx.save_for_backward(step_keeps, weight_hh, *saved)
        ctx.projected_shape = projected.shape
        return th.cat((hidden[0], hidden[1]), dim=-1)

    @staticmethod
    @once_differentiable
    def backward(
        ctx: Any, grad_output: th.Tensor
    ) -> tuple[th.Tensor, None, th.Tensor | None, th.Tensor]:
        step_keeps, weight_hh, *saved = ctx.saved_tensors
        batch, steps, six_gates = ctx.projected_shape
        hidden_size = weight_hh.shape[1]
        two_gates = 2 * hidden_size
        # The output's gradient, as the final hidden state (2, batch, H), contiguous as
        # autograd's (a reduction over the batch adds in memory order).
        grad_hidden = grad_output.view(batch, 2, hidden_size).transpose(0, 1).contiguous()
        grad_steps = grad_output.new_empty(steps, 2, batch, six_gates // 2)
        grad_weight: th.Tensor | None = None
        grad_bias: th.Tensor | None = None
        for step in reversed(range(steps)):
            previous, from_hidden, reset_update, candidate, weight = saved[5 * step : 5 * step + 5]
            reset = reset_update[..., :hidden_size]
            first = step == 0
            # h' = n * w (first step) or lerp(h, n, w).
            grad_candidate = grad_hidden * weight
            grad_weight_gate = grad_hidden * (candidate if first else candidate - previous)
            # w = keep * (1 - z): the gradient of z.
            grad_update = -(grad_weight_gate * step_keeps[step])
            grad_pre_candidate = th.ops.aten.tanh_backward(grad_candidate, candidate)
            grad_reset = grad_pre_candidate * from_hidden[..., two_gates:]
            grad_from_hidden_n = grad_pre_candidate * reset
            grad_pre_gates = th.ops.aten.sigmoid_backward(
                th.cat((grad_reset, grad_update), dim=-1), reset_update
            )
            grad_steps[step, ..., :two_gates] = grad_pre_gates
            grad_steps[step, ..., two_gates:] = grad_pre_candidate
            if first:
                # from_hidden is the bias, broadcast over the batch by the two sums.
                step_bias = th.cat(
                    (grad_pre_gates.sum(1, keepdim=True), grad_from_hidden_n.sum(1, keepdim=True)),
                    dim=-1,
                )
            else:
                grad_from_hidden = th.cat((grad_pre_gates, grad_from_hidden_n), dim=-1)
                step_bias = grad_from_hidden.sum(1, keepdim=True)
                step_weight = previous.transpose(1, 2).bmm(grad_from_hidden)
                grad_weight = step_weight if grad_weight is None else grad_weight + step_weight
                grad_hidden = grad_hidden * (1 - weight) + grad_from_hidden.bmm(
                    weight_hh.transpose(1, 2)
                )
            grad_bias = step_bias if grad_bias is None else grad_bias + step_bias
        assert grad_bias is not None
        # Back to the projections' layout (batch, T, 6H): the backward direction's step t is
        # message T - 1 - t.
        grad_projected = grad_output.new_empty(batch, steps, 2, six_gates // 2)
        grad_projected[:, :, 0] = grad_steps[:, 0].transpose(0, 1)
        grad_projected[:, :, 1] = grad_steps[:, 1].flip(0).transpose(0, 1)
        return grad_projected.view(batch, steps, six_gates), None, grad_weight, grad_bias


class CADTCExtractor(BaseFeaturesExtractor):
    """Message encoder + bi-GRU information extraction (+ skip connection) of CADTC.

    :param observation_space: the flat joint-observation Box.
    :param num_neighbours: M, neighbour slots in the joint observation (``observed_uavs``).
    :param encoder_arch: hidden sizes of the message encoder; the last is the message size.
    :param gru_hidden_size: GRU units per direction (the integrated message has twice this).
    :param skip_connection: concatenate the own message to the integrated one (CADTC) or not
        (CADTC-noSC).
    :param activation_fn: activation of the encoder.
    :param observation_encoder: ``"mlp"`` (the paper): the message encoder is an MLP over the
        local observation; ``"sets"``: a permutation-invariant Deep Sets encoder over its SN
        and UAV blocks (:class:`sb3_uav.cadtc.set_encoder.ObservationSetEncoder`) with
        ``encoder_arch`` as its output MLP, so any ``observed_sensors`` fits.
    :param observed_sensors: SN blocks of each local observation (``"sets"`` only; the
        scenario's ``observed_sensors``).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        num_neighbours: int = DEFAULT_NUM_NEIGHBOURS,
        encoder_arch: Sequence[int] = (128, 128),
        gru_hidden_size: int = 64,
        skip_connection: bool = True,
        activation_fn: type[nn.Module] = nn.ReLU,
        observation_encoder: str = "mlp",
        observed_sensors: int | None = None,
    ) -> None:
        # The project's one integer check: numpy integers pass as Python ints, as everywhere.
        num_neighbours = check_int(num_neighbours, "CADTC num_neighbours", 0)
        encoder_arch = list(encoder_arch) if isinstance(encoder_arch, Sequence) else encoder_arch
        if not isinstance(encoder_arch, list) or not encoder_arch:
            raise ValueError(
                f"encoder_arch must be a non-empty list of sizes, got {encoder_arch!r}"
            )
        encoder_arch = [check_int(size, "CADTC encoder_arch entries", 1) for size in encoder_arch]
        gru_hidden_size = check_int(gru_hidden_size, "CADTC gru_hidden_size", 1)
        if not isinstance(skip_connection, bool):
            raise ValueError(f"skip_connection must be a bool, got {skip_connection!r}")
        layout = joint_layout_of(observation_space, num_neighbours)
        message_size = encoder_arch[-1]
        features_dim = 2 * gru_hidden_size + (message_size if skip_connection else 0)
        super().__init__(observation_space, features_dim)
        self.layout = layout
        self.skip_connection = skip_connection
        self.observation_encoder = observation_encoder
        if observation_encoder == "sets":
            if observed_sensors is None:
                raise ValueError("observation_encoder 'sets' needs observed_sensors")
            rest = layout.local_size - OWN_FEATURES - SENSOR_FEATURES * int(observed_sensors)
            self.encoder: nn.Module = ObservationSetEncoder(
                observed_sensors,
                rest // UAV_FEATURES,
                output_arch=encoder_arch,
                activation_fn=activation_fn,
            )
        elif observation_encoder == "mlp":
            self.encoder = nn.Sequential(
                *create_mlp(layout.local_size, -1, encoder_arch, activation_fn)
            )
        else:
            raise ValueError(
                f"observation_encoder must be 'mlp' or 'sets', got {observation_encoder!r}"
            )
        self.information_extraction = MaskedBiGRU(message_size, gru_hidden_size)

    def messages(self, observations: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Own and neighbour messages ``(batch, M + 1, message)`` and the step mask."""
        layout = self.layout
        batch = observations.shape[0]
        local = observations[:, : layout.neighbours_slice.stop].reshape(
            batch, layout.num_neighbours + 1, layout.local_size
        )
        valid = observations[:, layout.mask_slice]
        step_mask = th.cat((valid.new_ones(batch, 1), valid), dim=1)
        return self.encoder(local), step_mask

    def forward(self, observations: th.Tensor) -> th.Tensor:
        messages, step_mask = self.messages(observations)
        integrated = self.information_extraction(messages, step_mask)
        if self.skip_connection:
            return th.cat((integrated, messages[:, 0]), dim=-1)
        return integrated


class LocalObservationExtractor(BaseFeaturesExtractor):
    """Keeps the agent's own local observation ``o_n`` out of its joint observation.

    :param observation_space: the flat joint-observation Box.
    :param num_neighbours: M, neighbour slots in the joint observation.
    """

    def __init__(
        self, observation_space: spaces.Space, num_neighbours: int = DEFAULT_NUM_NEIGHBOURS
    ) -> None:
        layout = joint_layout_of(observation_space, num_neighbours)
        super().__init__(observation_space, layout.local_size)
        self.local_size = layout.local_size

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return observations[:, : self.local_size]


class CADTCPolicy(TD3Policy):
    """TD3/DDPG policy of CADTC: communication-assisted actor, decentralized ``Q(o_n, a_n)``.

    Takes TD3Policy's arguments; the differences are the defaults: ``features_extractor_class``
    is :class:`CADTCExtractor` (configure it through ``features_extractor_kwargs``:
    ``num_neighbours``, ``encoder_arch``, ``gru_hidden_size``, ``skip_connection``) and
    ``net_arch`` is ``{"pi": [128, 128, 64], "qf": [128, 128, 64]}`` (authors' README). The
    critics have their own extractor, so ``share_features_extractor`` must stay False.

    :param critic_observation: ``"local"`` (the paper): the critics read the local observation
        only, through a :class:`LocalObservationExtractor`; ``"joint"``: they read the whole
        joint observation (own and neighbours' observations and the mask), which gives each
        critic the information to tell its own action's effect from its neighbours';
        ``"state"``: they read the local observation and the global state that ends each
        observation (every UAV's position, every sensor's position, AoI and undelivered
        data), while the actor reads only the joint observation before it.
    :param state_size: the global state's length S at the end of each observation
        (``sb3_uav.envs.observation.global_state_size``): at least 1 with
        ``critic_observation="state"``, 0 otherwise.
    :param critic_layer_norm: a LayerNorm after each hidden layer of each critic's Q-network
        (:class:`sb3_uav.cadtc.critics.LayerNormCritic`), for many gradient steps per sample;
        the actor is unchanged. False (the default) builds the plain ``ContinuousCritic``.
    """

    # SB3 types it as any Space; this policy's is the flat joint-observation Box (its
    # constructor's type, which the extractors check: joint_layout_of, prefix_space).
    observation_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = CADTCExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_observation: str = "local",
        state_size: int = 0,
        critic_layer_norm: bool = False,
    ) -> None:
        check_critic_observation("CADTCPolicy", critic_observation, CRITIC_OBSERVATIONS, state_size)
        if not isinstance(critic_layer_norm, bool):
            raise ValueError(f"critic_layer_norm must be true or false, got {critic_layer_norm!r}")
        self.critic_observation = critic_observation
        self.state_size = state_size
        self.critic_layer_norm = critic_layer_norm
        if share_features_extractor:
            raise ValueError(
                "CADTCPolicy: share_features_extractor must be False (the critic reads only "
                "the local observation, the actor the joint one)"
            )
        features_extractor_kwargs = dict(features_extractor_kwargs or {})
        self.num_neighbours = features_extractor_kwargs.get(
            "num_neighbours", DEFAULT_NUM_NEIGHBOURS
        )
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=DEFAULT_NET_ARCH if net_arch is None else net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            n_critics=n_critics,
            share_features_extractor=False,
        )

    def make_features_extractor(self) -> BaseFeaturesExtractor:
        if self.state_size == 0:
            return super().make_features_extractor()
        return ObservationPrefixExtractor(
            self.observation_space,
            self.features_extractor_class,
            self.state_size,
            **self.features_extractor_kwargs,
        )

    def make_critic(
        self, features_extractor: BaseFeaturesExtractor | None = None
    ) -> ContinuousCritic:
        if self.critic_observation == "state":
            joint = prefix_space(self.observation_space, self.state_size)
            local_size = joint_layout_of(joint, self.num_neighbours).local_size
            extractor: BaseFeaturesExtractor = LocalAndStateExtractor(
                self.observation_space, local_size, self.state_size
            )
        elif self.critic_observation == "joint":
            extractor = FlattenExtractor(self.observation_space)
        else:
            extractor = LocalObservationExtractor(self.observation_space, self.num_neighbours)
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, extractor)
        critic_class = LayerNormCritic if self.critic_layer_norm else ContinuousCritic
        return critic_class(**critic_kwargs).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {
            **super()._get_constructor_parameters(),
            "critic_observation": self.critic_observation,
            "state_size": self.state_size,
            "critic_layer_norm": self.critic_layer_norm,
        }


class CADTCnoSCPolicy(CADTCPolicy):
    """CADTC-noSC, the ablation: as :class:`CADTCPolicy` but ``skip_connection`` defaults to
    False, so the policy MLP sees only the integrated message."""

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        *args: Any,
        features_extractor_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        kwargs["features_extractor_kwargs"] = {
            "skip_connection": False,
            **(features_extractor_kwargs or {}),
        }
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)


class CADTCActorCriticPolicy(ActorCriticPolicy):
    """SB3's PPO ``ActorCriticPolicy`` with CADTC's message features: the policy and value
    heads read the output of a :class:`CADTCExtractor` (message encoder + bi-GRU + skip
    connection) over each UAV's joint observation, so PPO learns on what a CADTC actor reads.

    Takes ActorCriticPolicy's arguments; the only difference is the default
    ``features_extractor_class`` (:class:`CADTCExtractor`, configured through
    ``features_extractor_kwargs``). It acts in any action space PPO supports: the target
    actions of ``sb3_uav.vec_env.TargetActions`` (``--algo cadtc-ppo-targets``) or velocities.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        features_extractor_class: type[BaseFeaturesExtractor] = CADTCExtractor,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            features_extractor_class=features_extractor_class,
            **kwargs,
        )
