"""The authors'-code scenario: the instant uplink, the energy weighting, the YAML scenarios and
``--config NAME`` in every subcommand."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test
from sb3_uav.envs import UAVAoIBatch, UAVAoIConfig, physics, uav_aoi_v0

from sb3_uav.baselines.heuristics import make_heuristic
from sb3_uav.baselines.planner import PlannerPolicy, aoi_lower_bound
from sb3_uav.benchmark.command import preset_from_args
from sb3_uav.cli import commands as cli
from sb3_uav.cli_args import SCENARIO_NAMES, config_from_args
from sb3_uav.scenarios import load_scenario, scenario_names, scenario_values

# C_n / C_max at the defaults: (1 + 3 ||v||^2 0.04) / 1.12.
SPEED_RATIO_SQ = 0.04

# One UAV flies 40 m east onto two SNs 10 m apart, hovers there, flies back: the instant
# uplink serves both at once, TDMA shares the band between them (13.95 Mbit/s each at 0 and
# 10 m, so each 20 Mbit upload needs 2 slots). A third SN is never covered.
LINE = {
    "uav_positions": [[10.0, 50.0]],
    "sensor_positions": [[50.0, 50.0], [60.0, 50.0], [150.0, 150.0]],
}
LINE_ACTIONS = [[1.0, 0.0], [0.0, 0.0], [-1.0, 0.0]]


def run_line(uplink: str) -> list[dict[str, np.ndarray]]:
    config = UAVAoIConfig(num_uavs=1, num_sensors=3, wind_std_mps=0.0, uplink=uplink)
    core = UAVAoIBatch(config)
    core.reset(seed=0, options=LINE)
    return [core.step(np.array([[action]]))[3] for action in LINE_ACTIONS]


def test_instant_uplink_resets_a_covered_sns_aoi_at_once():
    infos = run_line("instant")
    # Slot 1: both SNs under the UAV complete at once; slot 2: again (AoI stays 1); slot 3:
    # the UAV is 40 m away, beyond the 20 m radius: every AoI grows by one.
    np.testing.assert_array_equal(
        [info["aoi"][0] for info in infos], [[1, 1, 2], [1, 1, 3], [2, 2, 4]]
    )
    np.testing.assert_array_equal(
        [info["completed"][0] for info in infos],
        [[True, True, False], [True, True, False], [False, False, False]],
    )
    np.testing.assert_array_equal([int(info["served"][0, 0]) for info in infos], [2, 2, 0])
    # The instant uplink's rate: infinite for an active SN, 0 for an inactive one.
    np.testing.assert_array_equal(infos[0]["rate_bps"][0], [np.inf, np.inf, 0.0])
    np.testing.assert_array_equal(infos[2]["rate_bps"][0], [0.0, 0.0, 0.0])


def test_tdma_on_the_same_flight_needs_two_slots_for_two_sns():
    # The contrast, and the default left as it was: two active SNs share the band, so each
    # upload is partial in slot 1 and completes in slot 2.
    infos = run_line("tdma")
    np.testing.assert_array_equal(
        [info["aoi"][0] for info in infos], [[2, 2, 2], [1, 1, 3], [2, 2, 4]]
    )
    assert infos[0]["rate_bps"][0, 0] == pytest.approx(13.95e6, rel=1e-3)


def test_instant_uplink_in_the_shadow_worlds_of_the_difference_reward():
    # Two UAVs, each above one SN: without UAV n its SN is uncovered and ages, so UAV n's
    # difference reward is lambda * (its SN's shadow AoI - 1) / K - its own energy term.
    config = UAVAoIConfig(
        num_uavs=2, num_sensors=2, wind_std_mps=0.0, uplink="instant", reward_mode="difference"
    )
    core = UAVAoIBatch(config)
    core.reset(
        options={
            "uav_positions": [[50.0, 50.0], [150.0, 150.0]],
            "sensor_positions": [[50.0, 50.0], [150.0, 150.0]],
        }
    )
    hover = np.zeros((1, 2, 2))
    energy = 1.0 / 1.12
    for slot in (1, 2, 3):
        _, rewards, _, info = core.step(hover)
        np.testing.assert_array_equal(info["aoi"][0], [1, 1])
        np.testing.assert_array_equal(core.shadow_aoi_slots[0], [[slot + 1, 1], [1, slot + 1]])
        assert rewards[0] == pytest.approx(-(0.5 * 1.0 + 0.5 * 2 * energy), rel=1e-12)
        expected = 0.5 * slot / 2 - 0.5 * energy
        np.testing.assert_allclose(info["agent_reward"][0], [expected, expected], rtol=1e-12)


# Two UAVs at full speed and at half speed, one SN out of reach (AoI 2 after the step).
TWO_UAVS = {"uav_positions": [[100.0, 100.0], [20.0, 20.0]], "sensor_positions": [[190.0, 10.0]]}
TWO_ACTIONS = np.array([[[0.6, 0.8], [0.3, 0.4]]])
# ||v||^2 = 1 and 0.25; C / C_max = 1 and (1 + 3 * 0.25 * 0.04) / 1.12 = 1.03 / 1.12.
PAPER_ENERGY = (1.0, 1.03 / 1.12)


@pytest.mark.parametrize(
    ("weighting", "energy_term"),
    [
        # The paper: (1 - lambda) sum_n C_n / C_max.
        ({}, 0.5 * (PAPER_ENERGY[0] + PAPER_ENERGY[1])),
        # The authors' code: (1 - lambda) 10 mean_n ||v_n||^2 = 0.5 * 10 * (1 + 0.25) / 2.
        (
            {"energy_normalisation": "min-max", "energy_weight": 10.0, "energy_over_uavs": "mean"},
            3.125,
        ),
        # Each choice on its own.
        ({"energy_normalisation": "min-max"}, 0.5 * 1.25),
        ({"energy_weight": 10.0}, 0.5 * 10.0 * (PAPER_ENERGY[0] + PAPER_ENERGY[1])),
        ({"energy_over_uavs": "mean"}, 0.5 * (PAPER_ENERGY[0] + PAPER_ENERGY[1]) / 2),
    ],
)
def test_energy_weighting_by_a_hand_computed_reward(weighting, energy_term):
    config = UAVAoIConfig(num_uavs=2, num_sensors=1, wind_std_mps=0.0, **weighting)
    core = UAVAoIBatch(config)
    core.reset(options=TWO_UAVS)
    _, rewards, _, info = core.step(TWO_ACTIONS)
    assert info["aoi"][0, 0] == 2
    assert rewards[0] == pytest.approx(-(0.5 * 2.0 + energy_term), rel=1e-12)
    # info["energy"] stays C_n / C_max whatever the reward weighs.
    np.testing.assert_allclose(info["energy"][0], PAPER_ENERGY, rtol=1e-12)


def test_difference_reward_uses_the_energy_weighting():
    # No SN is ever covered: r - r_{-n} is UAV n's own energy term only,
    # -(1 - lambda) 10 ||v_n||^2 / N = -2.5 and -0.625.
    config = load_scenario("authors-code", num_uavs=2, num_sensors=1, reward_mode="difference")
    core = UAVAoIBatch(config)
    # Inside the authors' 100 m area; after the move the UAVs are at (74, 82) and (22, 26).
    core.reset(
        options={"uav_positions": [[50.0, 50.0], [10.0, 10.0]], "sensor_positions": [[95.0, 5.0]]}
    )
    info = core.step(TWO_ACTIONS)[3]
    np.testing.assert_allclose(info["agent_reward"][0], [-2.5, -0.625], rtol=1e-12)


def test_energy_cost_at_the_paper_weighting_is_the_energy_fraction_itself():
    velocities = np.array([[0.6, 0.8], [0.0, 0.0], [0.1, -0.2]])
    fraction = physics.normalised_energy(velocities, SPEED_RATIO_SQ)
    assert physics.energy_cost(velocities, SPEED_RATIO_SQ, energy_fraction=fraction) is fraction
    np.testing.assert_array_equal(physics.energy_cost(velocities, SPEED_RATIO_SQ), fraction)
    # min-max is ||v||^2: 0 hovering, 1 at full speed.
    np.testing.assert_allclose(
        physics.energy_cost(velocities, SPEED_RATIO_SQ, "min-max"), [1.0, 0.0, 0.05], rtol=1e-12
    )
    with pytest.raises(ValueError, match="normalisation must be 'max' or 'min-max'"):
        physics.energy_cost(velocities, SPEED_RATIO_SQ, "minmax")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("uplink", "fdma", r"UAVAoIConfig.uplink must be one of \['tdma', 'instant'\], got 'fdma'"),
        (
            "energy_normalisation",
            "range",
            r"energy_normalisation must be one of \['max', 'min-max'\], got 'range'",
        ),
        ("energy_over_uavs", "max", r"energy_over_uavs must be one of \['sum', 'mean'\]"),
        ("energy_weight", -1.0, r"energy_weight must be in \[0.0, 1e\+06\], got -1.0"),
        ("energy_weight", 2e6, r"energy_weight must be in \[0.0, 1e\+06\], got 2000000.0"),
        ("energy_weight", "10", r"energy_weight must be a number in \[0.0, 1e\+06\]"),
        ("energy_weight", float("nan"), r"energy_weight must be finite"),
    ],
)
def test_new_fields_are_validated_with_the_field_and_allowed_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        UAVAoIConfig(**{field: value})
    with pytest.raises(ValueError, match=message):
        UAVAoIConfig().replace(**{field: value})


def test_the_paper_scenario_is_the_defaults():
    assert load_scenario("paper") == UAVAoIConfig()


def test_the_authors_code_scenario():
    config = load_scenario("authors-code")
    changed = {
        name: value
        for name, value in config.to_dict().items()
        if value != getattr(UAVAoIConfig(), name)
    }
    assert changed == {
        "area_size_m": 100.0,
        "altitude_m": 50.0,
        "comm_radius_m": 10.0,
        "los_a": 5.0,
        "los_b": 0.35,
        "collision_distance_m": 6.0,
        "collision_penalty": 0.5,
        "wind_std_mps": 0.0,
        "observed_sensors": 3,
        "uplink": "instant",
        "energy_normalisation": "min-max",
        "energy_weight": 10.0,
        "energy_over_uavs": "mean",
    }


def test_scenario_files_are_data_with_a_header_and_shipped_in_the_package():
    assert scenario_names() == ["authors-code", "paper"]
    assert sorted(SCENARIO_NAMES.split(", ")) == scenario_names()
    fields = set(UAVAoIConfig().to_dict()) - {"aoi_weight", "reward_mode"}
    for name in scenario_names():
        text = resources.files("sb3_uav.scenarios").joinpath(f"{name}.yaml").read_text("utf-8")
        assert text.startswith("# ")
        # Every field of the world is written out, each with its source; lambda and the
        # training reward are not part of a scenario.
        assert set(yaml.safe_load(text)) == fields
        assert scenario_values(name) == yaml.safe_load(text)


def test_a_scenario_by_path_and_a_mistyped_name(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("uplink: instant\nnum_uavs: 3\n")
    assert load_scenario(path) == UAVAoIConfig(uplink="instant", num_uavs=3)
    assert load_scenario(str(path), aoi_weight=0.2).aoi_weight == 0.2
    with pytest.raises(ValueError, match=r"'author-code' is neither a built-in scenario"):
        load_scenario("author-code")


COMMANDS = {
    "train": ["train", "--algo", "ddpg", "--out", "m"],
    "evaluate": ["evaluate", "--policy", "greedy"],
    "tune": ["tune", "--algo", "ddpg"],
    "transfer": ["transfer", "--out", "t"],
}


@pytest.mark.parametrize("name", ["paper", "authors-code"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_subcommand_reads_a_scenario_by_name_and_by_path(command, name):
    parse = cli.build_parser().parse_args
    path = str(resources.files("sb3_uav.scenarios").joinpath(f"{name}.yaml"))
    for scenario in (name, path):
        args = parse([*COMMANDS[command], "--config", scenario, "--set", "num_uavs=4"])
        assert config_from_args(args, args._parser) == load_scenario(name, num_uavs=4)


@pytest.mark.parametrize("name", ["paper", "authors-code"])
def test_benchmark_reads_a_scenario_into_the_preset(name):
    args = cli.build_parser().parse_args(["benchmark", "--preset", "quick", "--config", name])
    preset = preset_from_args(args)
    # The scenario's values, with the preset's reward_mode (not part of a scenario).
    assert preset.base_config == load_scenario(name, reward_mode="difference")
    if name == "authors-code":
        assert "--config area_size_m=100 " in preset.budget_line()


def test_a_benchmark_scenario_with_aoi_weight_is_refused(capsys, tmp_path):
    path = tmp_path / "lam.yaml"
    path.write_text("aoi_weight: 0.3\n")
    with pytest.raises(SystemExit):
        cli.main(["benchmark", "--preset", "quick", "--config", str(path), "--out", str(tmp_path)])
    assert "--config: a benchmark's scenario sets no aoi_weight" in capsys.readouterr().err


def test_evaluate_the_authors_scenario_through_the_cli(capsys):
    argv = ["evaluate", "--config", "authors-code", "--policy", "greedy", "--episodes", "2"]
    assert cli.main([*argv, "--json", "--no-progress"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["config"] == load_scenario("authors-code").to_dict()
    # No capacity bound for the instant uplink; the table says so.
    assert data["lower_bound"] is None
    assert cli.main([*argv, "--no-progress"]) == 0
    assert "lower bound: none for uplink='instant'" in capsys.readouterr().out


def test_a_mistyped_scenario_name_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--policy", "greedy", "--config", "authors"])
    assert exit_info.value.code == 2
    assert "--config 'authors' is neither a built-in scenario" in capsys.readouterr().err


def test_parallel_api_on_the_authors_scenario():
    parallel_api_test(uav_aoi_v0.parallel_env(load_scenario("authors-code")), num_cycles=30)


def test_the_lower_bound_refuses_the_instant_uplink_and_weighs_hovering_energy():
    with pytest.raises(ValueError, match="aoi_lower_bound needs uplink='tdma'"):
        aoi_lower_bound(load_scenario("authors-code"))
    # TDMA with the authors' energy weighting: hovering costs 0, so the return bound is
    # -lambda T mean_aoi_bound.
    paper = aoi_lower_bound(UAVAoIConfig())
    weighted = aoi_lower_bound(UAVAoIConfig(energy_normalisation="min-max", energy_weight=10.0))
    assert weighted.mean_aoi == paper.mean_aoi
    assert weighted.episode_return == pytest.approx(-0.5 * 25 * paper.mean_aoi, rel=1e-12)


def test_planner_rollouts_step_like_the_core_in_the_authors_scenario():
    # No wind in the authors' scenario: the planner's simulated slot is the core's slot.
    config = load_scenario("authors-code")
    core = UAVAoIBatch(config, num_envs=3)
    core.reset(seed=0)
    planner = PlannerPolicy(config)
    for _ in range(5):
        positions, aoi, bits = core.uav_positions_m, core.aoi_slots, core.remaining_bits
        velocities = planner.act_on_state(core)
        *_, sim_aoi, sim_bits, _, sim_rewards = planner.step_state(
            positions, core.sensor_positions_m, aoi, bits, velocities
        )
        _, rewards, _, _ = core.step(velocities)
        np.testing.assert_array_equal(sim_aoi, core.aoi_slots)
        # The instant uplink keeps every buffer full.
        np.testing.assert_array_equal(sim_bits, core.remaining_bits)
        assert np.all(sim_bits == config.data_size_bits)
        np.testing.assert_allclose(sim_rewards, rewards, rtol=1e-12)


@pytest.mark.parametrize("policy", ["random", "greedy", "auction", "auction-local"])
def test_heuristics_read_the_three_observed_sensors(policy):
    config = load_scenario("authors-code")
    core = UAVAoIBatch(config, num_envs=2)
    obs = core.reset(seed=0)
    heuristic = make_heuristic(policy, config, seed=0)
    assert heuristic.input_size == 2 + 4 * 3 + 3 * 2
    actions, _ = heuristic.predict(obs.reshape(-1, obs.shape[-1]))
    assert actions.shape == (2 * config.num_uavs, 2)
    # Inside the action space (random draws in the box; the env projects them on the disc).
    assert np.all(np.abs(actions) <= 1.0)


@settings(max_examples=100, derandomize=True, deadline=None, database=None)
@given(
    normalisation=st.sampled_from(["max", "min-max"]),
    over_uavs=st.sampled_from(["sum", "mean"]),
    weight=st.one_of(st.sampled_from([0.0, 1.0e6]), st.floats(0.0, 1.0e6)),
    reward_mode=st.sampled_from(["team", "difference"]),
    num_uavs=st.integers(1, 4),
    seed=st.integers(0, 2**16),
)
def test_instant_uplink_invariants_under_any_energy_weighting(
    normalisation, over_uavs, weight, reward_mode, num_uavs, seed
):
    config = load_scenario(
        "authors-code",
        num_uavs=num_uavs,
        energy_normalisation=normalisation,
        energy_over_uavs=over_uavs,
        energy_weight=weight,
        reward_mode=reward_mode,
    )
    core = UAVAoIBatch(config, num_envs=2)
    core.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        _, rewards, _, info = core.step(rng.uniform(-1.5, 1.5, (2, num_uavs, 2)))
        # A covered SN completes in its slot; an uncovered one ages; buffers stay full.
        np.testing.assert_array_equal(info["completed"], info["active"])
        assert np.array_equal(info["aoi"] == 1, info["active"])
        assert np.all(info["rate_bps"][info["active"]] == np.inf)
        assert np.all(info["rate_bps"][~info["active"]] == 0.0)
        assert np.all(core.remaining_bits == config.data_size_bits)
        assert np.all(np.isfinite(rewards)) and np.all(np.isfinite(info["agent_reward"]))
        # The energy term lies between hovering (0) and full speed (w_E per UAV, / N: mean).
        energy_term = -rewards - config.aoi_weight * info["aoi"].mean(axis=-1)
        energy_term -= config.collision_penalty * info["collided"].sum(axis=-1)
        top = (1 - config.aoi_weight) * weight * (1 if over_uavs == "mean" else num_uavs)
        assert np.all(energy_term >= -1e-9 * max(1.0, top)) and np.all(
            energy_term <= top * (1 + 1e-12) + 1e-9
        )
