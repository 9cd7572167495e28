"""evaluate_on_heldout: hand-checked metrics, confidence intervals, seeding, input checks, the
view read from the model, the checks and output of `sb3-uav evaluate --model`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from sb3_uav.envs import ObservationLayout, UAVAoIBatch, UAVAoIConfig
from sb3_uav.envs.uav_aoi.joint_observation import core_joint_observations

from sb3_uav.baselines.heuristics import GreedyPolicy, RandomPolicy
from sb3_uav.baselines.planner import PlannerPolicy
from sb3_uav.cli import commands as cli
from sb3_uav.evaluation import (
    EVAL_SEED_OFFSET,
    METRICS,
    EvaluationResult,
    check_model,
    check_training_seed,
    confidence_half_width,
    evaluate_on_heldout,
    evaluation_seed,
)
from sb3_uav.learners.factory import make_model
from sb3_uav.learners.model_files import load_model, zip_learner
from sb3_uav.training.run import TrainingRun

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
TINY = {"buffer_size": 500}


class Hover:
    """Every UAV hovers (zero action); counts its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return np.zeros((observation.shape[0], 2), dtype=np.float32), None


def test_hand_checked_episode_of_a_hovering_uav():
    # A 1 m area keeps the lone UAV within 1.5 m of the lone SN: the SN is always active and
    # its rate, ~27.9 Mbit/s at H = 100 m, lies in [S/2, S) for S = 40 Mbit, so every upload
    # takes exactly two slots. AoI after each slot: 2, 1, 2, 1, ..., 2 (13 twos, 12 ones).
    config = UAVAoIConfig(
        area_size_m=1.0, num_uavs=1, num_sensors=1, wind_std_mps=0.0, data_size_bits=4.0e7
    )
    result = evaluate_on_heldout(Hover(), config, n_episodes=3, seed=0)
    energy = config.min_energy_fraction
    np.testing.assert_allclose(result.mean_aoi, 38 / 25)
    np.testing.assert_allclose(result.mean_energy, energy)
    np.testing.assert_array_equal(result.collisions, 0)
    np.testing.assert_array_equal(result.served, 12)
    lam = config.aoi_weight
    np.testing.assert_allclose(result.episode_return, -(lam * 38 + (1 - lam) * 25 * energy))
    summary = result.summary()
    assert summary["mean_aoi"] == {"mean": pytest.approx(38 / 25), "ci95": pytest.approx(0.0)}


def test_collisions_count_uav_slots():
    # Two hovering UAVs 1 m apart (collision distance 5 m) collide in all 25 slots: 50.
    config = UAVAoIConfig(area_size_m=1.0, num_uavs=2, num_sensors=1, wind_std_mps=0.0)
    result = evaluate_on_heldout(Hover(), config, n_episodes=2)
    np.testing.assert_array_equal(result.collisions, 2 * config.episode_length)


def test_confidence_half_width_by_hand():
    # n = 4, sample std sqrt(5/3), t_{0.975, 3} = 3.182446305284263 (t table).
    expected = 3.182446305284263 * math.sqrt(5.0 / 3.0) / math.sqrt(4.0)
    assert confidence_half_width(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(expected)
    assert math.isnan(confidence_half_width(np.array([1.0])))
    with pytest.raises(ValueError, match="confidence"):
        confidence_half_width(np.array([1.0, 2.0]), confidence=1.0)


def test_summary_and_json_dict():
    result = EvaluationResult(
        mean_aoi=[1.0, 2.0, 3.0, 4.0],
        mean_energy=[0.5] * 4,
        collisions=[0, 0, 1, 1],
        episode_return=[-1.0] * 4,
        served=[3, 3, 3, 3],
        seed=2,
    )
    summary = result.summary()
    assert set(summary) == set(METRICS)
    assert summary["mean_aoi"]["mean"] == pytest.approx(2.5)
    assert summary["mean_aoi"]["ci95"] == pytest.approx(confidence_half_width([1, 2, 3, 4]))
    assert summary["mean_energy"] == {"mean": 0.5, "ci95": 0.0}
    data = json.loads(json.dumps(result.to_dict()))
    assert data["n_episodes"] == 4 and data["seed"] == 2
    assert data["env_seed"] == EVAL_SEED_OFFSET + 2
    assert data["episodes"]["collisions"] == [0, 0, 1, 1]
    assert data["config"] == UAVAoIConfig().to_dict()
    with pytest.raises(ValueError):
        result.mean_aoi[0] = 9.0
    single = EvaluationResult([1.0], [1.0], [0], [-1.0], [0], seed=0).to_dict()
    assert single["summary"]["mean_aoi"]["ci95"] is None
    with pytest.raises(ValueError, match="same number"):
        EvaluationResult([1.0, 2.0], [1.0], [0], [-1.0], [0], seed=0)


def test_same_seed_same_results_and_seeds_differ():
    config = UAVAoIConfig()
    first = evaluate_on_heldout(RandomPolicy(config, seed=1), config, n_episodes=4, seed=3)
    again = evaluate_on_heldout(RandomPolicy(config, seed=1), config, n_episodes=4, seed=3)
    for name in METRICS:
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    other = evaluate_on_heldout(RandomPolicy(config, seed=1), config, n_episodes=4, seed=4)
    assert not np.array_equal(first.mean_aoi, other.mean_aoi)


def test_layouts_come_from_the_offset_seed():
    config = UAVAoIConfig()
    result = evaluate_on_heldout(GreedyPolicy(config), config, n_episodes=3, seed=5)
    core = UAVAoIBatch(config, num_envs=3)
    obs = core.reset(seed=EVAL_SEED_OFFSET + 5)
    aoi_sum = np.zeros(3)
    for _ in range(config.episode_length):
        actions, _ = GreedyPolicy(config).predict(obs.reshape(-1, obs.shape[-1]))
        obs, _, _, info = core.step(actions.reshape(3, config.num_uavs, 2))
        aoi_sum += info["mean_aoi"]
    np.testing.assert_allclose(result.mean_aoi, aoi_sum / config.episode_length)


def test_batches_are_chunked():
    config = UAVAoIConfig(num_uavs=2, num_sensors=3)
    hover = Hover()
    evaluate_on_heldout(hover, config, n_episodes=5, max_envs_per_batch=2)
    assert hover.calls == 3 * config.episode_length
    result = evaluate_on_heldout(GreedyPolicy(config), config, n_episodes=5, max_envs_per_batch=2)
    again = evaluate_on_heldout(GreedyPolicy(config), config, n_episodes=5, max_envs_per_batch=2)
    assert result.n_episodes == 5
    np.testing.assert_array_equal(result.episode_return, again.episode_return)
    # Different layouts in every episode, including across chunks.
    assert np.unique(result.episode_return).size == 5


def test_observation_fn_feeds_the_policy():
    config = UAVAoIConfig()
    shapes = []

    def local(core):
        shapes.append(core.uav_positions_m.shape)
        return core.observe()

    default = evaluate_on_heldout(GreedyPolicy(config), config, n_episodes=2)
    custom = evaluate_on_heldout(GreedyPolicy(config), config, n_episodes=2, observation_fn=local)
    np.testing.assert_array_equal(default.mean_aoi, custom.mean_aoi)
    assert shapes == [(2, config.num_uavs, 2)] * config.episode_length
    with pytest.raises(ValueError, match="observation_fn must return"):
        evaluate_on_heldout(Hover(), config, n_episodes=2, observation_fn=lambda core: np.zeros(3))


def test_seeds_are_disjoint_from_training_seeds():
    assert check_training_seed(0) == 0
    assert check_training_seed(EVAL_SEED_OFFSET - 1) == EVAL_SEED_OFFSET - 1
    for bad in (EVAL_SEED_OFFSET, -1, 1.5, True):
        with pytest.raises(ValueError, match="training seed"):
            check_training_seed(bad)
    assert evaluation_seed(0) == EVAL_SEED_OFFSET
    assert evaluation_seed(123) >= EVAL_SEED_OFFSET


def test_bad_arguments_raise():
    config = UAVAoIConfig()
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate_on_heldout(Hover(), config, n_episodes=0)
    with pytest.raises(ValueError, match="evaluation seed"):
        evaluate_on_heldout(Hover(), config, n_episodes=1, seed=-1)
    with pytest.raises(ValueError, match="max_envs_per_batch"):
        evaluate_on_heldout(Hover(), config, n_episodes=1, max_envs_per_batch=0)
    with pytest.raises(ValueError, match="config must be a UAVAoIConfig"):
        evaluate_on_heldout(Hover(), config={"num_uavs": 2})

    class WrongShape:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((1, 2)), None

    with pytest.raises(ValueError, match="expected \\(5, 2\\)"):
        evaluate_on_heldout(WrongShape(), config, n_episodes=1)


def test_progress_bar_runs(capsys):
    evaluate_on_heldout(Hover(), UAVAoIConfig(), n_episodes=1, progress_bar=True)
    assert "evaluate" in capsys.readouterr().err


def test_summary_only_without_episodes():
    result = evaluate_on_heldout(Hover(), SMALL, n_episodes=2)
    assert "episodes" not in result.to_dict(episodes=False)
    assert len(result.to_dict()["episodes"]["mean_aoi"]) == 2


def test_the_view_comes_from_the_model():
    # A CADTC model made in plain Python evaluates without an observation_fn.
    cadtc = make_model("cadtc", config=SMALL, **TINY)
    check = check_model(cadtc, SMALL)
    assert check.view == "joint"
    core = UAVAoIBatch(SMALL, num_envs=2)
    core.reset(seed=0)
    np.testing.assert_array_equal(check.observation_fn(core), core_joint_observations(core))
    inferred = evaluate_on_heldout(cadtc, SMALL, n_episodes=3, seed=2)
    given = evaluate_on_heldout(
        cadtc, SMALL, n_episodes=3, seed=2, observation_fn=core_joint_observations
    )
    np.testing.assert_array_equal(inferred.episode_return, given.episode_return)
    assert check_model(cadtc.policy, SMALL).view == "joint"
    ddpg = make_model("ddpg", config=SMALL, **TINY)
    assert check_model(ddpg, SMALL) == check_model(GreedyPolicy(SMALL), SMALL)
    assert check_model(ddpg, SMALL).view == "local"
    maddpg = make_model("maddpg", config=SMALL, **TINY)
    assert check_model(maddpg, SMALL).view == "centralized"
    assert evaluate_on_heldout(maddpg, SMALL, n_episodes=2).n_episodes == 2
    # The oracle still gets the core.
    assert check_model(PlannerPolicy(SMALL), SMALL).view == "state"
    assert evaluate_on_heldout(PlannerPolicy(SMALL), SMALL, n_episodes=2).n_episodes == 2


def test_a_check_is_handed_on_for_its_own_scenario_only():
    ddpg = make_model("ddpg", config=SMALL, **TINY)
    check = check_model(ddpg, SMALL)
    handed = evaluate_on_heldout(ddpg, SMALL, n_episodes=2, model_check=check)
    made = evaluate_on_heldout(ddpg, SMALL, n_episodes=2)
    np.testing.assert_array_equal(handed.episode_return, made.episode_return)
    with pytest.raises(ValueError, match="model_check is the check of another scenario"):
        evaluate_on_heldout(ddpg, SMALL.replace(num_uavs=3), n_episodes=1, model_check=check)


def test_the_local_layout_is_recovered_from_its_size():
    for sensors, uavs in ((1, 0), (2, 2), (5, 3)):
        layout = ObservationLayout(sensors, uavs)
        assert ObservationLayout.from_size(layout.size, uavs) == layout
    with pytest.raises(ValueError, match="no local observation with observed_uavs=2 has 13"):
        ObservationLayout.from_size(13, 2)


def test_observation_size_mismatches_and_transfers_are_named():
    ddpg = make_model("ddpg", config=SMALL, **TINY)
    more = SMALL.replace(observed_sensors=3)
    with pytest.raises(ValueError, match="fits observed_sensors=2 with observed_uavs=2"):
        evaluate_on_heldout(ddpg, more, n_episodes=1)
    with pytest.raises(ValueError, match=r"trained with observed_sensors=2 \(here 3\)"):
        check_model(ddpg, more, trained_config=SMALL)
    cadtc = make_model("cadtc", config=SMALL, **TINY)
    with pytest.raises(ValueError, match="a CADTC policy reads the joint view"):
        check_model(cadtc, more)
    # Another team size and sensor count with the same observation size: a transfer.
    bigger = SMALL.replace(num_uavs=3, num_sensors=6)
    notes = check_model(ddpg, bigger, trained_config=SMALL).notes
    assert len(notes) == 1 and "transfer evaluation" in notes[0]
    assert "N=2 UAVs, K=3 sensors" in notes[0] and "evaluated with N=3, K=6" in notes[0]
    assert check_model(ddpg, bigger).notes == ()  # training scenario unknown
    maddpg = make_model("maddpg", config=SMALL, **TINY)
    (note,) = check_model(maddpg, bigger).notes  # N is in its (N, d) observation space
    assert "trained with N=2 UAVs and is evaluated with N=3" in note
    assert evaluate_on_heldout(maddpg, bigger, n_episodes=2).n_episodes == 2


# sb3-uav evaluate --model ---------------------------------------------------------------------

SCENARIO = ["--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5"]


def saved(tmp_path, algo, yaml_algo=None, name=None):
    """An (untrained) model saved as from Python; with ``yaml_algo``, a run YAML beside it."""
    path = tmp_path / f"{name or algo}.zip"
    make_model(algo, config=SMALL, **TINY).save(path)
    if yaml_algo is not None:
        run = TrainingRun(algo=yaml_algo, config=SMALL, out=path.with_suffix(""))
        run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    return path


def evaluate(capsys, path, *extra):
    code = cli.main(["evaluate", "--model", str(path), "--episodes", "2", "--no-progress", *extra])
    assert code == 0
    return capsys.readouterr().out


def usage_error(capsys, path, *extra):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--model", str(path), "--episodes", "1", *extra])
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_cli_evaluates_a_model_saved_from_python(tmp_path, capsys):
    path = saved(tmp_path, "cadtc")
    assert zip_learner(path).name == "cadtc"
    _, learner, trained = load_model(path)
    assert learner.name == "cadtc" and trained is None
    out = evaluate(capsys, path, *SCENARIO)
    assert "no run configuration beside" in out and "learner cadtc read from the zip" in out
    assert "scenario: the defaults changed by the command line" in out
    # The table's title states the scenario it ran.
    assert "N=2 UAVs, K=3 SNs, lambda=0.5, T=5" in out and "observed: 2 SNs, 2 UAVs" in out
    data = json.loads(evaluate(capsys, path, *SCENARIO, "--json"))
    assert data["algo"] == "cadtc" and data["config"]["num_uavs"] == 2
    assert "episodes" not in data and set(data["summary"]) == set(METRICS)
    assert "learner cadtc read from the zip" in data["notes"][0]
    data = json.loads(evaluate(capsys, path, *SCENARIO, "--json", "--per-episode"))
    assert len(data["episodes"]["mean_aoi"]) == 2


def test_cli_learner_of_a_zip_tells_shared_policies_apart(tmp_path):
    for algo in ("ddpg", "td3", "maddpg", "matd3", "cadtc-nosc"):
        assert zip_learner(saved(tmp_path, algo)).name == algo


def test_cli_refuses_an_observation_size_the_model_cannot_read(tmp_path, capsys):
    path = saved(tmp_path, "ddpg", yaml_algo="ddpg")
    err = usage_error(capsys, path, "--set", "observed_sensors=3")
    assert "reads observations of shape (16,)" in err
    assert "trained with observed_sensors=2 (here 3)" in err


def test_cli_notices_a_transfer_evaluation(tmp_path, capsys):
    path = saved(tmp_path, "ddpg", yaml_algo="ddpg")
    out = evaluate(capsys, path, "--set", "num_uavs=3")
    assert "transfer evaluation" in out and "N=3 UAVs" in out
    assert "transfer evaluation" not in evaluate(capsys, path)


@pytest.mark.parametrize(("algo", "label"), [("ddpg", "maddpg"), ("maddpg", "ddpg")])
def test_cli_refuses_a_zip_its_yaml_labels_as_another_learner(tmp_path, capsys, algo, label):
    path = saved(tmp_path, algo, yaml_algo=label)
    err = usage_error(capsys, path)
    assert f"labels the model {label}" in err and "holds a" in err
    assert "do not belong together" in err


def test_cli_refuses_an_invalid_yaml_beside_the_model(tmp_path, capsys):
    path = saved(tmp_path, "ddpg")
    config_path = path.with_suffix(".yaml")
    config_path.write_text("algo: ddpg\nscenario: [unclosed\n")
    assert "is not valid YAML" in usage_error(capsys, path)
    config_path.write_text("- a\n- list\n")
    assert "must hold a mapping, got list" in usage_error(capsys, path)
    config_path.write_text("seed: 0\n")
    assert "is not an sb3-uav run configuration" in usage_error(capsys, path)
    config_path.write_text("algo: ddpg\nscenario: {num_uavs: 0}\n")
    assert "scenario: " in usage_error(capsys, path)
