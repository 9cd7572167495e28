"""The decentralized auction teacher and the behaviour-cloning warm start."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.uav_aoi.joint_observation import joint_observations

from sb3_uav.baselines.heuristics import (
    AuctionPolicy,
    JointAuctionPolicy,
    LocalAuctionPolicy,
    make_heuristic,
)
from sb3_uav.evaluation import EVAL_SEED_OFFSET, check_model, evaluate_on_heldout
from sb3_uav.imitation import (
    ImitationSpec,
    bc_reference_of,
    collect_demonstrations,
    pretrain_actor,
)
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.hyperparam_checks import validate_hyperparams

SMALL = {"episodes": 4, "gradient_steps": 20, "batch_size": 64}


def test_joint_auction_with_every_uav_a_neighbour_is_the_pooled_auction():
    # With N = observed_uavs + 1 each UAV's joint observation holds the whole team: its own
    # auction then has the same bidders and SNs as AuctionPolicy's pooled one (only the
    # order of the bidders differs, which matters only for exact ties).
    config = UAVAoIConfig(num_uavs=3, observed_uavs=2, observed_sensors=2)
    core = UAVAoIBatch(config, num_envs=40)
    local = core.reset(seed=3)
    joint = joint_observations(local, core.uav_positions_m, config.observed_uavs)
    pooled, _ = AuctionPolicy(config).predict(local.reshape(-1, local.shape[-1]))
    decentralized, _ = JointAuctionPolicy(config).predict(joint.reshape(-1, joint.shape[-1]))
    np.testing.assert_allclose(decentralized, pooled, atol=1e-6)


def test_joint_auction_without_neighbours_bids_on_its_own_sensors_only():
    config = UAVAoIConfig(num_uavs=1, observed_uavs=2)
    policy = JointAuctionPolicy(config)
    core = UAVAoIBatch(config, num_envs=8)
    local = core.reset(seed=0)
    joint = joint_observations(local, core.uav_positions_m, config.observed_uavs)
    alone, _ = AuctionPolicy(config).predict(local.reshape(-1, local.shape[-1]))
    actions, _ = policy.predict(joint.reshape(-1, joint.shape[-1]))
    np.testing.assert_allclose(actions, alone, atol=1e-6)


def test_joint_auction_reads_the_joint_view_and_rejects_local_observations():
    config = UAVAoIConfig()
    policy = make_heuristic("auction-joint", config)
    assert check_model(policy, config).view == "joint"
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.predict(np.zeros((5, policy.layout.size)))
    result = evaluate_on_heldout(policy, config, n_episodes=4, seed=0)
    assert np.all(np.isfinite(result.episode_return))


def test_local_auction_is_the_joint_auction_with_every_message_lost():
    config = UAVAoIConfig()
    core = UAVAoIBatch(config, num_envs=16)
    local = core.reset(seed=1)
    joint = joint_observations(local, core.uav_positions_m, config.observed_uavs)
    # Zero every neighbour block and its mask: what the joint auction knows at loss p = 1.
    layout = JointAuctionPolicy(config).joint_layout
    lost = joint.copy()
    lost[..., local.shape[-1] : layout.mask_slice.start] = 0.0
    lost[..., layout.mask_slice] = 0.0
    alone, _ = JointAuctionPolicy(config).predict(lost.reshape(-1, lost.shape[-1]))
    actions, _ = LocalAuctionPolicy(config).predict(local.reshape(-1, local.shape[-1]))
    np.testing.assert_allclose(actions, alone, atol=1e-6)
    # Each UAV decides on its own row: a batch of one row gives the same action.
    single, _ = LocalAuctionPolicy(config).predict(local[0, 3])
    np.testing.assert_allclose(single, actions[3], atol=1e-6)


def test_ddpg_keeps_the_local_auction_in_its_objective():
    config = UAVAoIConfig()
    model = make_model(
        "ddpg",
        config=config,
        n_envs=1,
        seed=0,
        imitation={**SMALL, "teacher": "auction-local", "bc_alpha": 2.5},
    )
    assert check_model(make_heuristic("auction-local", config), config).view == "local"
    assert model.imitation_result.spec.teacher == "auction-local"
    assert hasattr(model.critic, "td_q1_forward")


def test_demonstrations_label_the_students_inputs_with_the_teachers_actions():
    config = UAVAoIConfig()
    teacher = JointAuctionPolicy(config)
    student = make_model("cadtc", config=config, n_envs=1, seed=0)
    observations, actions = collect_demonstrations(teacher, student, config, 3, 0, 0.3)
    assert observations.shape == (3 * config.episode_length * config.num_uavs, teacher.input_size)
    # Student and teacher read the same view here, so each label is the teacher's action on
    # the recorded input (the exploration noise changes the states visited, not the labels).
    np.testing.assert_allclose(teacher.predict(observations)[0], actions, atol=1e-6)
    again = collect_demonstrations(teacher, student, config, 3, 0, 0.3)
    np.testing.assert_array_equal(again[0], observations)
    other = collect_demonstrations(teacher, student, config, 3, 1, 0.3)
    assert not np.array_equal(other[0], observations)


def test_demonstrations_never_use_held_out_layouts():
    config = UAVAoIConfig()
    student = make_model("ddpg", config=config, n_envs=1, seed=0)
    with pytest.raises(ValueError, match="seed must be in"):
        collect_demonstrations(AuctionPolicy(config), student, config, 1, EVAL_SEED_OFFSET, 0.0)


def test_pretraining_fits_the_actor_and_copies_it_to_the_target():
    config = UAVAoIConfig()
    model = make_model("ddpg", config=config, n_envs=1, seed=0)
    teacher = AuctionPolicy(config)
    observations, actions = collect_demonstrations(teacher, model, config, 4, 5, 0.3)
    inputs = th.as_tensor(observations)

    def error() -> float:
        with th.no_grad():
            return float(((model.actor(inputs) - th.as_tensor(actions)) ** 2).mean())

    before = error()
    spec = ImitationSpec(teacher="auction", episodes=4, gradient_steps=300, batch_size=64)
    result = pretrain_actor(model, config, spec, seed=5)
    assert error() < 0.7 * before
    assert result.samples == len(observations)
    for fitted, target in zip(
        model.actor.parameters(), model.actor_target.parameters(), strict=True
    ):
        assert th.equal(fitted, target)


def test_make_model_warm_starts_from_the_imitation_section():
    config = UAVAoIConfig()
    model = make_model("cadtc", config=config, n_envs=1, seed=0, imitation=SMALL)
    assert model.imitation_result.spec == ImitationSpec(**SMALL)
    assert model.imitation_result.samples == 4 * config.episode_length * config.num_uavs


@pytest.mark.parametrize(
    ("imitation", "message"),
    [
        ({"teacher": "random"}, "imitation.teacher must be one of"),
        ({"episodes": 0}, "imitation.episodes must be an integer >= 1"),
        ({"learning_rate": -1.0}, "imitation.learning_rate must be a finite number > 0"),
        ({"epochs": 3}, r"unknown key\(s\) \['epochs'\]"),
        ({"bc_alpha": 0.0}, "imitation.bc_alpha must be a finite number > 0 or null"),
        ({"critic_warmup_episodes": -1}, "imitation.critic_warmup_episodes must be an integer"),
        ([1, 2], "imitation must be a mapping"),
    ],
)
def test_bad_imitation_sections_are_refused_before_anything_runs(imitation, message):
    with pytest.raises(ValueError, match=message):
        validate_hyperparams("cadtc", {"imitation": imitation})


def test_imitation_is_refused_for_the_centralized_learners():
    with pytest.raises(ValueError, match="per-agent learners only, not maddpg"):
        validate_hyperparams("maddpg", {"imitation": {}})


def test_the_critic_warmup_leaves_the_cloned_actor_as_it_is_and_trains_the_critic():
    config = UAVAoIConfig()
    imitation = {**SMALL, "critic_warmup_episodes": 1000}
    model = make_model(
        "cadtc",
        config=config,
        n_envs=1,
        seed=0,
        imitation=imitation,
        learning_starts=0,
        batch_size=32,
    )
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    model.learn(2 * config.episode_length * config.num_uavs)
    assert all(th.equal(a, b) for a, b in zip(actor, model.actor.parameters(), strict=True))
    assert not all(th.equal(a, b) for a, b in zip(critic, model.critic.parameters(), strict=True))


def td3_bc_batch(alpha: float, rows: int):
    """A CADTC model keeping the joint auction in its objective (TD3+BC, ``bc_alpha``), and
    ``rows`` of its recorded observations with the teacher's actions on them."""
    config = UAVAoIConfig()
    model = make_model(
        "cadtc", config=config, n_envs=1, seed=0, imitation={**SMALL, "bc_alpha": alpha}
    )
    observations, _ = collect_demonstrations(JointAuctionPolicy(config), model, config, 1, 0, 0.0)
    obs = th.as_tensor(observations[:rows])
    teacher = th.as_tensor(JointAuctionPolicy(config).predict(observations[:rows])[0])
    return model, obs, teacher


def test_the_kept_cloning_term_is_td3_bc_s():
    alpha = 2.0
    model, obs, teacher = td3_bc_batch(alpha, 64)
    other = th.zeros_like(teacher)
    with th.no_grad():
        plain = model.critic.td_q1_forward(obs, other)
        np.testing.assert_allclose(
            model.critic.q1_forward(obs, teacher),
            model.critic.td_q1_forward(obs, teacher),
            atol=1e-6,
        )
        expected = plain - plain.abs().mean() / alpha * (teacher**2).sum(dim=-1, keepdim=True)
        np.testing.assert_allclose(model.critic.q1_forward(obs, other), expected, rtol=1e-5)


def test_a_teacher_that_reads_another_view_cannot_stay_in_the_objective():
    with pytest.raises(ValueError, match="reads the student's own observations"):
        make_model("cadtc", n_envs=1, imitation={**SMALL, "teacher": "auction", "bc_alpha": 2.5})


def test_the_cloning_terms_scale_is_a_constant_of_the_actor_gradient():
    """TD3+BC's lambda = alpha / mean|Q| is a constant of each update: the gradient w.r.t.
    the actions is that of Q - mean|Q| / alpha * ||a - teacher||^2 with mean|Q| held fixed
    (values under no_grad cannot show whether it is detached)."""
    alpha = 2.0
    model, obs, teacher = td3_bc_batch(alpha, 32)
    actions = th.zeros_like(teacher).uniform_(-1.0, 1.0, generator=th.Generator().manual_seed(0))
    moved = actions.clone().requires_grad_(True)
    model.critic.q1_forward(obs, moved).mean().backward()
    fixed = actions.clone().requires_grad_(True)
    q_value = model.critic.td_q1_forward(obs, fixed)
    scale = float(q_value.detach().abs().mean()) / alpha
    (q_value - scale * ((fixed - teacher) ** 2).sum(dim=-1, keepdim=True)).mean().backward()
    np.testing.assert_allclose(moved.grad, fixed.grad, rtol=1e-5, atol=1e-8)


def test_the_critic_warmup_counts_every_uavs_slots():
    """SB3 counts one timestep per UAV-slot, so a warm-up of one episode is T * N timesteps:
    the actor objective is 0 up to the last of them and the TD one from then on."""
    config = UAVAoIConfig()
    model = make_model(
        "cadtc",
        config=config,
        n_envs=1,
        seed=0,
        imitation={**SMALL, "critic_warmup_episodes": 1},
    )
    observations, _ = collect_demonstrations(JointAuctionPolicy(config), model, config, 1, 0, 0.0)
    obs = th.as_tensor(observations[:8])
    actions = th.zeros(8, 2)
    warmup = config.episode_length * config.num_uavs
    with th.no_grad():
        assert model.critic.td_q1_forward(obs, actions).abs().min() > 0
        model.num_timesteps = warmup - 1
        assert th.equal(model.critic.q1_forward(obs, actions), th.zeros(8, 1))
        model.num_timesteps = warmup
        np.testing.assert_array_equal(
            model.critic.q1_forward(obs, actions), model.critic.td_q1_forward(obs, actions)
        )


@pytest.mark.parametrize(
    ("imitation", "message"),
    [
        ({"dagger_rounds": -1}, "imitation.dagger_rounds must be an integer >= 0"),
        ({"dagger_rounds": 1.5}, "imitation.dagger_rounds must be an integer"),
        ({"bc_reference": "planner"}, r"imitation.bc_reference must be one of \['teacher'"),
    ],
)
def test_bad_dagger_settings_are_refused(imitation, message):
    with pytest.raises(ValueError, match=message):
        validate_hyperparams("cadtc", {"imitation": imitation})


class _Hover:
    """A stand-in student actor that always hovers (action 0): where it flies is known."""

    def __init__(self, model):
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(self, observations, deterministic=True):
        return np.zeros((len(observations), 2), dtype=np.float32), None


def test_in_a_dagger_round_the_student_flies_and_the_teacher_labels():
    config = UAVAoIConfig(wind_std_mps=0.0)
    teacher = JointAuctionPolicy(config)
    student = _Hover(make_model("cadtc", config=config, n_envs=1, seed=0))
    rows = config.episode_length * config.num_uavs
    observations, actions = collect_demonstrations(
        teacher, student, config, 2, 0, 0.0, dagger_round=1
    )
    np.testing.assert_allclose(teacher.predict(observations)[0], actions, atol=1e-6)
    # The teacher flies toward SNs; the hovering student never moves, so every slot of an
    # episode records the same own position (the first two features) for each UAV. Rows
    # are slot-major: (slot, layout, UAV).
    positions = observations[:, :2].reshape(config.episode_length, 2, config.num_uavs, 2)
    np.testing.assert_array_equal(positions, np.broadcast_to(positions[:1], positions.shape))
    assert np.abs(actions).max() > 0.5
    assert observations.shape[0] == 2 * rows
    # Each round draws its own layouts, reproducibly.
    again, _ = collect_demonstrations(teacher, student, config, 2, 0, 0.0, dagger_round=1)
    np.testing.assert_array_equal(again, observations)
    other, _ = collect_demonstrations(teacher, student, config, 2, 0, 0.0, dagger_round=2)
    assert not np.array_equal(other[:, :2], observations[:, :2])


def test_dagger_rounds_add_the_students_states_to_the_data():
    config = UAVAoIConfig()
    model = make_model(
        "cadtc", config=config, n_envs=1, seed=0, imitation={**SMALL, "dagger_rounds": 2}
    )
    assert model.imitation_result.samples == 3 * 4 * config.episode_length * config.num_uavs
    # Each round reports its fit, the actor then in evaluation mode.
    rounds = []
    student = make_model("cadtc", config=config, n_envs=1, seed=0)
    spec = ImitationSpec(**SMALL, dagger_rounds=2)
    result = pretrain_actor(
        student,
        config,
        spec,
        on_round=lambda index, mse: rounds.append((index, mse, student.policy.training)),
    )
    assert [index for index, _, _ in rounds] == [0, 1, 2]
    assert rounds[-1][1] == result.final_loss and not any(mode for _, _, mode in rounds)


def test_the_planner_is_kept_in_the_objective_through_the_frozen_clone():
    config = UAVAoIConfig()
    model = make_model(
        "cadtc",
        config=config,
        n_envs=1,
        seed=0,
        imitation={**SMALL, "teacher": "planner", "bc_alpha": 2.0, "bc_reference": "clone"},
    )
    reference = bc_reference_of(model)
    assert reference is not None and not any(p.requires_grad for p in reference.parameters())
    observations, _ = collect_demonstrations(JointAuctionPolicy(config), model, config, 1, 0, 0.0)
    obs = th.as_tensor(observations[:32])
    with th.no_grad():
        cloned = model.actor(obs)
        np.testing.assert_allclose(reference(obs), cloned, atol=1e-6)
        # The clone's own action costs nothing; another action the TD3+BC penalty.
        np.testing.assert_allclose(
            model.critic.q1_forward(obs, cloned), model.critic.td_q1_forward(obs, cloned), atol=1e-6
        )
        other = th.zeros_like(cloned)
        plain = model.critic.td_q1_forward(obs, other)
        expected = plain - plain.abs().mean() / 2.0 * ((other - cloned) ** 2).sum(-1, keepdim=True)
        np.testing.assert_allclose(model.critic.q1_forward(obs, other), expected, rtol=1e-5)
    # Training moves the actor, never the reference.
    before = [p.detach().clone() for p in reference.parameters()]
    model.learning_starts = 0
    model.learn(2 * config.episode_length * config.num_uavs)
    assert all(th.equal(a, b) for a, b in zip(before, reference.parameters(), strict=True))


def test_the_planner_cannot_be_the_objectives_reference_itself():
    with pytest.raises(ValueError, match="or bc_reference 'clone'"):
        make_model("cadtc", n_envs=1, imitation={**SMALL, "teacher": "planner", "bc_alpha": 2.5})
