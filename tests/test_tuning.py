"""Optuna studies: search spaces, a study per learner, pruning, divergence, Pareto, storages."""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import math
import os

import numpy as np
import optuna
import pytest
import sb3_uav.tuning.cli  # registers `sb3-uav tune`
import sb3_uav.tuning.objective
import torch
import yaml
from optuna.trial import TrialState
from sb3_uav.envs import UAVAoIConfig
from sb3_uav.tuning import PRUNERS, SAMPLERS
from sb3_uav.tuning.objective import Objective, TuningSetup
from sb3_uav.tuning.samplers import (
    load_space,
    param_sampler,
    parse_space,
    space_path,
    to_hyperparams,
)
from sb3_uav.tuning.storage import (
    DEFAULT_STORAGE_FILE,
    Heartbeat,
    StorageError,
    make_storage,
    normalise_url,
)
from sb3_uav.tuning.study import (
    SETUP_ATTR,
    check_space,
    export_hyperparams,
    make_pruner,
    make_sampler,
    open_study,
    pareto_rows,
    run_study,
    write_plots,
)
from stable_baselines3 import PPO
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_uav.cli import commands as cli
from sb3_uav.learners.factory import make_model, sb3_kwargs
from sb3_uav.learners.registry import (
    LEARNERS,
    default_hyperparams,
    get_learner,
    load_hyperparams,
    merge_hyperparams,
    slots_per_env,
)
from sb3_uav.training.callbacks import DivergenceGuard, TrainingDiverged
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.trainer import train

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
FAST = {"learning_starts": 40, "batch_size": 32, "buffer_size": 5_000, "gradient_steps": 1}
SCENARIO_ARGS = ["--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5"]
BUDGET_ARGS = ["--env-steps", "100", "--n-envs", "2", "--eval-freq", "40", "--eval-episodes", "3"]
# The study tests run on the budget above (slow) and, in the default suite, on a smoke budget:
# the same code path and assertions, a few dozen timesteps per trial.
SMOKE = {"timesteps": 64, "eval_freq": 32, "eval_episodes": 1}
SMOKE_BUDGET_ARGS = [
    "--env-steps", "32", "--n-envs", "2", "--eval-freq", "16", "--eval-episodes", "1",
]  # fmt: skip
FULL_OR_SMOKE = pytest.mark.parametrize(
    "budget", [pytest.param({}, marks=pytest.mark.slow, id="full"), pytest.param(SMOKE, id="smoke")]
)
ALL_LEARNERS = ("cadtc", "cadtc-nosc", "ddpg", "td3", "maddpg", "matd3")


@pytest.fixture(autouse=True)
def one_torch_thread():
    # Tiny networks: one thread is several times faster than two on a busy 2-core machine.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def small_setup(algo: str = "ddpg", **changes) -> TuningSetup:
    values = {
        "algo": algo,
        "config": SMALL,
        "timesteps": 200,
        "seeds": (0,),
        "n_envs": 2,
        "eval_freq": 80,
        "eval_episodes": 3,
        "hyperparams": FAST,
    }
    values.update(changes)
    return TuningSetup(**values)


def sqlite(tmp_path, name: str = "studies.db"):
    return make_storage(f"sqlite:///{tmp_path / name}")


def new_study(tmp_path, setup, name="study", sampler="random", pruner="none", storage=None):
    storage = storage if storage is not None else sqlite(tmp_path)
    return open_study(setup, name, storage, make_sampler(sampler, seed=0), make_pruner(pruner))


def run_tune(argv, capsys):
    code = cli.main(["tune", *argv])
    return code, capsys.readouterr()


# Search spaces ---------------------------------------------------------------------------


OFF_POLICY = sorted(a for a in LEARNERS if issubclass(LEARNERS[a].algorithm, OffPolicyAlgorithm))
ON_POLICY = sorted(set(LEARNERS) - set(OFF_POLICY))


def test_the_learners_split_into_off_and_on_policy():
    assert {"ippo", "mappo", "ippo-targets"} <= set(ON_POLICY) and "cadtc" in OFF_POLICY
    assert all(LEARNERS[name].algorithm is PPO for name in ON_POLICY)


@pytest.mark.parametrize("algo", OFF_POLICY)
def test_every_registered_learner_has_a_space_whose_samples_build_sb3_kwargs(algo):
    space = load_space(algo)
    assert {"learning_rate", "one_minus_gamma", "tau", "noise_sigma", "net_arch"} <= {
        p.name for p in space.parameters
    }
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    for _ in range(10):
        trial = study.ask()
        hyperparams, scenario = to_hyperparams(space, space.sample(trial))
        assert scenario == {}
        assert 0.8 <= hyperparams["gamma"] <= 0.995
        assert hyperparams["batch_size"] in (64, 128, 256, 512, 1024)
        # The authors' regime of the defaults and the results: updates per joint episode,
        # never SB3's gradient_steps / train_freq (another update-to-data regime).
        assert not {"gradient_steps", "train_freq"} & set(hyperparams)
        assert hyperparams["updates_per_episode"] in (0.5, 1, 2)
        kwargs = sb3_kwargs(merge_hyperparams(default_hyperparams(algo), hyperparams))
        assert kwargs["action_noise"] is not None
        study.tell(trial, 0.0)


@pytest.mark.parametrize("algo", ON_POLICY)
def test_every_ppo_learner_has_a_space_whose_samples_build_a_model(algo):
    space = load_space(algo)
    assert {"learning_rate", "one_minus_gamma", "n_epochs", "clip_range", "ent_coef"} <= {
        p.name for p in space.parameters
    }
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    for _ in range(5):
        trial = study.ask()
        hyperparams, scenario = to_hyperparams(space, space.sample(trial))
        assert scenario == {} and 0.8 <= hyperparams["gamma"] <= 0.995
        assert hyperparams["n_steps"] in (25, 50, 100)
        model = make_model(algo, config=SMALL, n_envs=1, seed=0, hyperparams=hyperparams)
        assert model.n_epochs == hyperparams["n_epochs"]
        study.tell(trial, 0.0)


@pytest.mark.parametrize(
    ("algo", "space"), [(a, None) for a in LEARNERS] + [("cadtc", "imitation")]
)
def test_every_shipped_space_fits_its_learner_at_every_end(algo, space):
    path = None if space is None else str(space_path(f"{algo}-{space}"))
    check_space(TuningSetup(algo=algo, space_file=path))


def test_a_grace_period_must_exceed_the_heartbeat_interval():
    assert Heartbeat(10, 11).grace_period == 11 and Heartbeat(10).grace_period is None
    with pytest.raises(ValueError, match="--grace-period 10 must be larger than"):
        Heartbeat(10, 10)


def test_the_imitation_space_samples_valid_warm_start_recipes():
    """The warm-start study's space: every sample is an ``imitation`` section the learner
    accepts, the planner always with the frozen clone as the objective's reference (it cannot
    be asked for actions on observations), and the shipped recipe lies inside every range."""
    from sb3_uav.tuning.samplers import space_path

    from sb3_uav.imitation import ImitationSpec
    from sb3_uav.learners.hyperparam_checks import validate_hyperparams

    space = load_space("cadtc", space_path("cadtc-imitation"))
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    teachers = set()
    for _ in range(12):
        trial = study.ask()
        hyperparams, scenario = to_hyperparams(space, space.sample(trial))
        spec = ImitationSpec.from_mapping(hyperparams["imitation"])
        validate_hyperparams("cadtc", hyperparams)
        assert scenario == {} and set(hyperparams) == {"imitation"}
        assert (spec.teacher, spec.bc_reference) in {
            ("auction-joint", "teacher"),
            ("planner", "clone"),
        }
        teachers.add(spec.teacher)
        study.tell(trial, 0.0)
    assert teachers == {"auction-joint", "planner"}
    recipe = {"episodes": 384, "gradient_steps": 3000, "bc_alpha": 2.5}
    ranges = {p.target: p for p in space.parameters}
    for key, value in recipe.items():
        parameter = ranges[f"imitation.{key}"]
        assert parameter.convert(value) == value


def test_conversion_of_tuner_parameters_to_hyperparameters_by_hand():
    space = load_space("cadtc")
    params = {
        "learning_rate": 1e-4,
        "one_minus_gamma": 0.04,
        "log2_batch_size": 8,
        "updates_per_episode": 0.5,
        "noise_sigma": 0.2,
        "noise_decay_episodes": 700,
        "net_arch": "small",
        "message_size": 32,
        "gru_hidden_size": 128,
        "not_in_space": 1,
    }
    hyperparams, scenario = to_hyperparams(space, params)
    assert scenario == {}
    assert hyperparams == {
        "learning_rate": 1e-4,
        "gamma": pytest.approx(0.96),
        "batch_size": 256,
        "updates_per_episode": 0.5,
        "action_noise": {"sigma": 0.2, "decay_episodes": 700},
        "policy_kwargs": {
            "net_arch": {"pi": [64, 64], "qf": [64, 64]},
            "features_extractor_kwargs": {"encoder_arch": [128, 32], "gru_hidden_size": 128},
        },
    }
    _, scenario = to_hyperparams(load_space("pareto"), {"aoi_weight": 0.25})
    assert scenario == {"aoi_weight": 0.25}


def test_the_td3_sampler_draws_its_own_parameters():
    trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)).ask()
    params = param_sampler("td3")(trial)
    assert params == trial.params
    assert {"policy_delay", "target_policy_noise"} <= set(params)
    assert 1 <= params["policy_delay"] <= 3


def test_fixed_hyperparams_are_not_searched():
    space = load_space("ddpg").without({"batch_size": 32, "action_noise": None, "tau": 0.01})
    names = {p.name for p in space.parameters}
    assert not names & {"log2_batch_size", "noise_type", "noise_sigma", "tau"}
    assert {"learning_rate", "one_minus_gamma", "net_arch"} <= names
    setup = small_setup("ddpg", hyperparams={**FAST, "action_noise": {"type": "normal"}})
    names = {p.name for p in setup.space.parameters}
    assert "noise_sigma" in names and "noise_type" not in names
    hyperparams, _ = setup.trial_settings({"noise_sigma": 0.3, "learning_rate": 1e-4}, 0)
    assert hyperparams["action_noise"] == {"type": "normal", "sigma": 0.3}
    assert hyperparams["batch_size"] == 32 and hyperparams["learning_rate"] == 1e-4


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"float": {"low": 0.1, "high": 1.0}}, "'to' must be a dotted path"),
        ({"float": {"low": 0.1, "high": 1.0}, "int": {"low": 1, "high": 2}, "to": "x"}, "one of"),
        ({"float": {"low": 0.0, "high": 1.0, "log": True}, "to": "x"}, "low > 0"),
        ({"float": {"low": 2.0, "high": 1.0}, "to": "x"}, "low 2.0 > high 1.0"),
        ({"int": {"low": 1.5, "high": 3}, "to": "x"}, "finite int"),
        ({"float": {"low": 0.1, "high": 1.0}, "to": "x", "transform": "cube"}, "transform"),
        ({"categorical": [[64, 64]], "to": "x"}, "name structured values"),
        ({"categorical": ["a", "b"], "to": "x", "values": {"a": 1}}, "map exactly"),
        ({"categorical": ["a"], "to": "x", "ranges": 1}, "unknown keys"),
    ],
)
def test_bad_search_space_entries_give_clear_errors(entry, message):
    with pytest.raises(ValueError, match="parameter 'p'") as error:
        parse_space({"p": entry}, name="bad.yaml")
    assert message in str(error.value)


def test_unknown_learner_or_missing_space_file(tmp_path):
    with pytest.raises(ValueError, match="unknown learner 'ppo'"):
        load_space("ppo")
    with pytest.raises(ValueError, match="does not exist"):
        load_space("ddpg", tmp_path / "missing.yaml")


# Studies ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("budget", "train_timesteps"),
    [pytest.param({}, 120, marks=pytest.mark.slow, id="full"), pytest.param(SMOKE, 64, id="smoke")],
)
@pytest.mark.parametrize("algo", ALL_LEARNERS)
def test_two_trial_study_per_learner_and_its_export_trains(tmp_path, algo, budget, train_timesteps):
    if algo not in LEARNERS:
        pytest.skip(f"learner {algo!r} is not registered in sb3_uav.learners.registry.LEARNERS")
    setup = small_setup(algo, **budget)
    study = new_study(tmp_path, setup)
    assert run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2) == 2
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2
    for trial in trials:
        assert math.isfinite(trial.value)
        assert trial.value == pytest.approx(np.mean(trial.user_attrs["seed_returns"]))
        assert trial.user_attrs["hyperparams"]["batch_size"] == 32
        assert list((tmp_path / "runs" / f"trial_{trial.number:04d}").rglob("events.out.*"))
    # The exported file is the resolved hyperparameters of the best trial, and trains.
    (path,) = export_hyperparams(study, tmp_path / "best.yaml")
    assert path.read_text().startswith("# sb3-uav tune: study 'study', trial ")
    exported = load_hyperparams(str(path))
    best = study.best_trial.user_attrs["hyperparams"]
    assert exported == merge_hyperparams(default_hyperparams(algo), best)
    run = TrainingRun(
        algo=algo,
        config=SMALL,
        env_steps=train_timesteps // slots_per_env(get_learner(algo), SMALL),
        n_envs=2,
        hyperparams=exported,
        out=tmp_path / "models" / "best",
        eval_freq=0,
    )
    assert train(run, progress_bar=False).num_timesteps >= train_timesteps


def test_median_pruner_prunes_a_trial_reporting_a_bad_value(tmp_path):
    setup = small_setup("ddpg", timesteps=240)
    study = open_study(
        setup,
        "pruned",
        sqlite(tmp_path),
        make_sampler("random", seed=0),
        make_pruner("median", n_startup_trials=1),
    )
    # A finished trial whose every intermediate return is far above anything reachable.
    study.add_trial(
        optuna.trial.create_trial(
            value=1e9, intermediate_values={step: 1e9 for step in range(0, 1000, 4)}
        )
    )
    run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2)
    trial = study.trials[1]
    assert trial.state == TrialState.PRUNED
    assert trial.user_attrs["pruned_reason"].startswith("pruned at step ")
    # Stopped at its first evaluation (80 timesteps), not after the full 240.
    assert list(trial.intermediate_values) == [80]


def test_median_pruner_also_prunes_between_seeds(tmp_path):
    setup = small_setup("ddpg", seeds=(0, 1), eval_freq=0)
    study = open_study(
        setup,
        "between-seeds",
        sqlite(tmp_path),
        make_sampler("random", seed=0),
        make_pruner("median", n_startup_trials=1),
    )
    study.add_trial(
        optuna.trial.create_trial(value=1e9, intermediate_values={s: 1e9 for s in range(500)})
    )
    run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2)
    trial = study.trials[1]
    assert trial.state == TrialState.PRUNED
    # The final evaluation of seed 0 was reported, seed 1 never trained.
    assert list(trial.intermediate_values) == [200]
    assert not (tmp_path / "runs" / "trial_0001" / "seed_1.zip").exists()


def test_diverged_trials_fail_with_their_reason_and_the_study_goes_on(tmp_path):
    # A learning rate of 1e30 (an infinite one is refused up front) turns the parameters into
    # inf/NaN at the first update.
    setup = small_setup("td3", hyperparams={**FAST, "learning_rate": 1e30})
    study = new_study(tmp_path, setup)
    assert run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2) == 2
    for trial in study.trials:
        assert trial.state == TrialState.FAIL
        assert trial.user_attrs["fail_reason"].startswith("diverged: ")
        assert trial.values is None
        reason = trial.user_attrs["fail_reason"]
        assert "_loss = nan after" in reason or "non-finite actor parameters" in reason
    with pytest.raises(ValueError, match="no complete trial"):
        export_hyperparams(study, tmp_path / "best.yaml")


def test_divergence_guard_stops_on_a_huge_loss():
    class Logger:
        name_to_value = {"train/critic_loss": 3e12}

    class Model:
        _n_updates = 1
        logger = Logger()
        num_timesteps = 64
        actor = torch.nn.Linear(2, 2)

    guard = DivergenceGuard(max_loss=1e10)
    guard.init_callback(Model())
    with pytest.raises(TrainingDiverged, match="critic_loss = 3e"):
        guard.on_rollout_start()
    Logger.name_to_value = {"train/critic_loss": float("nan")}
    Model._n_updates = 2
    with pytest.raises(TrainingDiverged, match="critic_loss = nan"):
        guard.on_rollout_start()


@FULL_OR_SMOKE
def test_interrupted_sqlite_study_resumes_and_reaches_its_trial_count(
    tmp_path, monkeypatch, budget
):
    setup = small_setup("ddpg", **budget)
    calls = []

    def interrupted_train(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return train(*args, **kwargs)

    monkeypatch.setattr(sb3_uav.tuning.objective, "train", interrupted_train)
    study = new_study(tmp_path, setup)
    with pytest.raises(KeyboardInterrupt):
        run_study(study, Objective(setup, tmp_path / "runs"), n_trials=3)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.FAIL]
    # A new process: a fresh storage object on the same file, the same call.
    resumed = new_study(tmp_path, setup, storage=sqlite(tmp_path))
    assert run_study(resumed, Objective(setup, tmp_path / "runs"), n_trials=3) == 2
    states = [t.state for t in resumed.trials]
    assert states.count(TrialState.COMPLETE) == 3
    assert [t.number for t in resumed.trials] == [0, 1, 2, 3]
    assert run_study(resumed, Objective(setup, tmp_path / "runs"), n_trials=3) == 0


def test_a_study_refuses_to_be_resumed_with_other_settings(tmp_path):
    storage = sqlite(tmp_path)
    study = new_study(tmp_path, small_setup("ddpg"), storage=storage)
    assert study.user_attrs[SETUP_ATTR]["timesteps"] == 200
    new_study(tmp_path, small_setup("ddpg"), storage=storage)
    with pytest.raises(ValueError, match=r"other settings \(timesteps differ\)"):
        new_study(tmp_path, small_setup("ddpg", timesteps=300), storage=storage)


@FULL_OR_SMOKE
def test_pareto_study_with_searched_aoi_weight(tmp_path, budget):
    setup = small_setup("ddpg", objective="pareto", **budget)
    study = new_study(tmp_path, setup, sampler="tpe")
    assert study.directions == [optuna.study.StudyDirection.MINIMIZE] * 2
    run_study(study, Objective(setup, tmp_path / "runs"), n_trials=3)
    for trial in study.trials:
        assert 0.0 <= trial.params["aoi_weight"] <= 1.0
        assert trial.user_attrs["aoi_weight"] == trial.params["aoi_weight"]
        assert trial.values == [trial.user_attrs["mean_aoi"], trial.user_attrs["mean_energy"]]
    rows = pareto_rows(study)
    assert rows
    for a in rows:
        for b in rows:
            dominates = a["mean_aoi"] <= b["mean_aoi"] and a["mean_energy"] <= b["mean_energy"]
            strictly = a["mean_aoi"] < b["mean_aoi"] or a["mean_energy"] < b["mean_energy"]
            assert not (dominates and strictly), "a Pareto row dominates another"
    written, skipped = write_plots(study, tmp_path / "plots")
    names = {path.name for path in written}
    assert {"pareto_front.png", "pareto_front.html"} <= names, skipped


@pytest.mark.parametrize(
    "budget_args",
    [
        pytest.param(BUDGET_ARGS, marks=pytest.mark.slow, id="full"),
        pytest.param(SMOKE_BUDGET_ARGS, id="smoke"),
    ],
)
def test_pareto_study_from_the_cli_with_a_grid(tmp_path, capsys, budget_args):
    code, out = run_tune(
        [
            "--algo", "ddpg", "--objective", "pareto", "--aoi-weight-grid", "0.2,0.8",
            "--sampler", "nsga2", "--population-size", "2", "--sampler-seed", "0",
            "--n-trials", "3", "--storage", f"sqlite:///{tmp_path / 's.db'}",
            "--hyperparams", str(write_yaml(tmp_path / "fast.yaml", FAST)),
            "--log-dir", str(tmp_path / "runs"), "--export", str(tmp_path / "front.yaml"),
            *budget_args, *SCENARIO_ARGS,
        ],
        capsys,
    )  # fmt: skip
    assert code == 0, out.err
    assert "Pareto front (" in out.out
    folder = tmp_path / "runs" / "ddpg-pareto"
    with (folder / "pareto_front.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert rows and {row["aoi_weight"] for row in rows} <= {"0.2", "0.8"}
    with (folder / "trials.csv").open() as handle:
        weights = [row["aoi_weight"] for row in csv.DictReader(handle)]
    assert weights == ["0.2", "0.8", "0.2"]
    for row in rows:
        exported = tmp_path / f"front_trial{row['trial']}.yaml"
        assert "--aoi-weight " + row["aoi_weight"] in exported.read_text()
    assert (folder / "plots" / "pareto_front.png").stat().st_size > 0


def write_yaml(path, values):
    path.write_text(yaml.safe_dump(values))
    return path


@pytest.mark.parametrize(
    ("budget_args", "train_timesteps"),
    [
        pytest.param(BUDGET_ARGS, "120", marks=pytest.mark.slow, id="full"),
        pytest.param(SMOKE_BUDGET_ARGS, "64", id="smoke"),
    ],
)
def test_single_study_from_the_cli_exports_a_file_train_reads(
    tmp_path, capsys, budget_args, train_timesteps
):
    storage = f"sqlite:///{tmp_path / 's.db'}"
    argv = [
        "--algo", "cadtc", "--n-trials", "2", "--sampler", "random", "--sampler-seed", "0",
        "--seeds-per-trial", "2", "--storage", storage, "--study-name", "cli",
        "--hyperparams", str(write_yaml(tmp_path / "fast.yaml", FAST)),
        "--log-dir", str(tmp_path / "runs"), "--export", str(tmp_path / "best.yaml"),
        *budget_args, *SCENARIO_ARGS,
    ]  # fmt: skip
    code, out = run_tune(argv, capsys)
    assert code == 0, out.err
    assert "trials: 2 complete" in out.out and "best trial " in out.out
    folder = tmp_path / "runs" / "cli"
    for name in ("optimization_history", "param_importances", "intermediate_values"):
        assert (folder / "plots" / f"{name}.png").exists()
        assert (folder / "plots" / f"{name}.html").exists()
    # Trial folders are named by trial number, one TensorBoard run per seed.
    assert sorted(p.name for p in (folder / "trial_0000").glob("seed_*_1")) == [
        "seed_0_1",
        "seed_1_1",
    ]
    code = cli.main(
        ["train", "--algo", "cadtc", "--env-steps", str(int(train_timesteps) // 2), "--n-envs", "2",
         "--eval-freq", "0",
         "--hyperparams", str(tmp_path / "best.yaml"), "--out", str(tmp_path / "models" / "b"),
         "--no-progress", *SCENARIO_ARGS]
    )  # fmt: skip
    assert code == 0
    # Calling it again resumes the finished study: no trial runs, the export is redone.
    code, out = run_tune(argv, capsys)
    assert code == 0 and "trials: 2 complete" in out.out


# Samplers, pruners, storages -------------------------------------------------------------


def test_every_sampler_and_pruner_builds_and_unknown_names_are_refused(capsys):
    for name in SAMPLERS:
        assert make_sampler(name, seed=3) is not None
    for name in PRUNERS:
        assert make_pruner(name) is not None
    with pytest.raises(ValueError, match=r"unknown sampler 'grid'; choose from \['tpe'"):
        make_sampler("grid")
    with pytest.raises(ValueError, match="unknown pruner"):
        make_pruner("hyperband")
    with pytest.raises(ValueError, match="'cmaes' optimises one objective"):
        make_sampler("cmaes", multi_objective=True)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["tune", "--algo", "ddpg", "--sampler", "grid"])
    assert exit_info.value.code == 2
    assert "argument --sampler: invalid choice: 'grid'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("redis://localhost/0", "unsupported --storage 'redis://localhost/0': use sqlite:///"),
        ("studies.db", "unsupported --storage 'studies.db'"),
        ("sqlite:////no/such/folder/x.db", "folder '/no/such/folder' does not exist"),
        ("sqlite://", "a SQLite URL is sqlite:///RELATIVE"),
        ("journal:////no/such/folder/x.log", "folder '/no/such/folder' does not exist"),
        # Nothing listens on port 1: refused at once. The password never shows.
        ("postgresql://me:s3cret@127.0.0.1:1/db", "cannot open --storage 'postgresql://me:***@"),
    ],
)
def test_bad_storage_urls_give_clear_errors(url, message, capsys):
    with pytest.raises(StorageError) as error:
        make_storage(url)
    assert message in str(error.value)
    assert "s3cret" not in str(error.value)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["tune", "--algo", "ddpg", "--storage", url, "--n-trials", "0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "s3cret" not in err


def test_the_readmes_postgresql_url_uses_the_installed_psycopg2(monkeypatch):
    # SQLAlchemy 2.1 maps a driver-less postgresql:// to psycopg 3; the extra installs psycopg2.
    readme = "postgresql://user:pass@host/db"
    assert normalise_url(readme) == "postgresql+psycopg2://user:pass@host/db"
    for url in ("postgresql+psycopg://u:p@h/db", "sqlite:///x.db", "mysql+pymysql://u@h/db"):
        assert normalise_url(url) == url
    # Nothing listens on port 1: the error is the refused connection, not a missing driver.
    with pytest.raises(StorageError) as error:
        make_storage("postgresql://user:pass@127.0.0.1:1/db")
    assert "cannot open --storage" in str(error.value)
    assert "Connection refused" in str(error.value)  # not "Failed to import DB access module"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *args: None)
    assert normalise_url(readme) == readme  # without psycopg2: SQLAlchemy's own choice


@pytest.mark.skipif(
    not os.environ.get("SB3_UAV_TEST_POSTGRES_URL"),
    reason='SB3_UAV_TEST_POSTGRES_URL is unset: eval "$(bash .ci/postgres.sh start)"',
)
def test_the_readmes_postgresql_url_form_opens_the_test_server(tmp_path):
    from sqlalchemy.engine import make_url

    url = make_url(os.environ["SB3_UAV_TEST_POSTGRES_URL"]).set(drivername="postgresql")
    readme_form = url.render_as_string(hide_password=False)
    assert readme_form.startswith("postgresql://")
    storage = make_storage(readme_form)
    open_study(small_setup("ddpg"), f"readme-url-{os.getpid()}", storage)


def test_default_storage_is_a_sqlite_file_in_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    storage = make_storage(None)
    open_study(small_setup("ddpg"), "default", storage)
    assert (tmp_path / DEFAULT_STORAGE_FILE).exists()
    assert storage.get_heartbeat_interval() == 60


@pytest.mark.parametrize(
    # Every journal write is an fsync'd append under a file lock, many per trial: seconds per
    # trial at nice 19 on a busy machine. The smoke version resumes a one-trial study.
    ("first", "total", "n_jobs"),
    [pytest.param(2, 5, 2, marks=pytest.mark.slow, id="full"), pytest.param(1, 2, 1, id="smoke")],
)
def test_journal_storage_runs_and_resumes_a_study(tmp_path, first, total, n_jobs):
    url = f"journal:///{tmp_path / 'journal.log'}"
    setup = small_setup("ddpg")

    def objective(trial):
        return setup.space.sample(trial)["learning_rate"]

    study = new_study(tmp_path, setup, storage=make_storage(url))
    assert run_study(study, objective, n_trials=first) == first
    study = new_study(tmp_path, setup, storage=make_storage(url))
    assert run_study(study, objective, n_trials=total, n_jobs=n_jobs) >= total - first
    assert len(study.get_trials(states=(TrialState.COMPLETE,))) >= total


def test_the_study_opens_in_optuna_dashboard(tmp_path):
    dashboard = pytest.importorskip("optuna_dashboard")
    storage = sqlite(tmp_path)
    study = new_study(tmp_path, small_setup("ddpg"), name="dash", storage=storage)
    study.optimize(lambda trial: trial.suggest_float("x", 0, 1), n_trials=2)
    app = dashboard.wsgi(storage)
    statuses = []

    def get(path):
        environ = {
            "REQUEST_METHOD": "GET",
            "PATH_INFO": path,
            "QUERY_STRING": "",
            "SERVER_NAME": "localhost",
            "SERVER_PORT": "80",
            "wsgi.url_scheme": "http",
            "wsgi.input": io.BytesIO(),
            "wsgi.errors": io.StringIO(),
        }
        body = b"".join(
            app(environ, lambda status, headers, exc_info=None: statuses.append(status))
        )
        return json.loads(body)

    (summary,) = get("/api/studies")["study_summaries"]
    assert summary["study_name"] == "dash"
    details = get(f"/api/studies/{summary['study_id']}")
    assert len(details["trials"]) == 2
    assert statuses == ["200 OK", "200 OK"]


def test_sigterm_in_a_trials_final_evaluation_fails_the_trial_and_exits_143(
    tmp_path, monkeypatch, capsys
):
    import signal

    import sb3_uav.tuning.objective as objective

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not interrupt the evaluation")

    monkeypatch.setattr(objective, "evaluate_on_heldout", terminated)
    storage = f"sqlite:///{tmp_path / 'studies.db'}"
    # A budget past learning_starts: a trial that cannot train fails before its evaluation.
    (tmp_path / "fast.yaml").write_text("learning_starts: 0\n")
    argv = [
        "tune", "--algo", "ddpg", "--n-trials", "2", "--env-steps", "16", "--n-envs", "2",
        "--eval-freq", "0", "--eval-episodes", "1", "--storage", storage, "--no-plots",
        "--log-dir", str(tmp_path / "runs"), "--hyperparams", str(tmp_path / "fast.yaml"),
        *SCENARIO_ARGS,
    ]  # fmt: skip
    assert cli.main(argv) == 128 + signal.SIGTERM
    assert "interrupted: rerun the same command" in capsys.readouterr().out
    study = optuna.load_study(study_name="ddpg-single", storage=storage)
    (trial,) = study.trials
    assert trial.state == TrialState.FAIL
    assert trial.user_attrs["fail_reason"] == "interrupted by SIGTERM"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"learning_rate": "abc"}, r"learning_rate = 'abc' is not a number in"),
        ({"learning_rate": True}, r"learning_rate = True is not a number in"),
        ({"learning_rate": 1.0}, r"learning_rate = 1.0 is not a number in"),
        ({"log2_batch_size": None}, r"log2_batch_size = None is not a number in"),
    ],
)
def test_enqueue_refuses_a_value_that_is_no_number_in_range_with_one_line(
    tmp_path, change, message
):
    import types
    from pathlib import Path

    import yaml
    from sb3_uav.tuning.cli import _enqueue
    from sb3_uav.tuning.samplers import load_space

    space = load_space("ddpg")
    shipped = Path(__file__).parents[1] / "docs/benchmark-data/tuning/ddpg/defaults-2k.yaml"
    defaults = yaml.safe_load(shipped.read_text())
    path = tmp_path / "enqueue.yaml"
    study = optuna.create_study()
    setup = types.SimpleNamespace(space=space)
    path.write_text(yaml.safe_dump(defaults))
    assert "learning_rate=" in _enqueue(study, setup, path)
    path.write_text(yaml.safe_dump({**defaults, **change}))
    with pytest.raises(ValueError, match=message):
        _enqueue(study, setup, path)


@pytest.mark.parametrize("algo", ON_POLICY)
def test_a_two_trial_ppo_study_completes_and_its_export_trains(tmp_path, algo):
    setup = small_setup(algo, hyperparams={"n_steps": 5}, timesteps=120, eval_freq=60)
    study = new_study(tmp_path, setup)
    assert run_study(study, Objective(setup, tmp_path / "runs"), n_trials=2) == 2
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2
    assert all(math.isfinite(t.value) for t in trials)
    (path,) = export_hyperparams(study, tmp_path / "best.yaml")
    exported = load_hyperparams(str(path))
    assert exported["n_steps"] == 5
    model = make_model(algo, config=SMALL, n_envs=2, seed=0, hyperparams=exported)
    # The rollout of 5 steps x 2 copies x N UAVs in the exported number of mini-batches
    # (whichever trial won: the winner depends on the evaluation layouts).
    rollout = 5 * 2 * SMALL.num_uavs
    assert model.batch_size == max(2, rollout // exported["minibatches"])
    model.learn(40)


def test_trials_are_scored_on_the_validation_layouts_by_default():
    """Issue 30.2: a study chooses its hyperparameters on evaluation seed 1 unless told."""
    from sb3_uav.tuning.objective import TuningSetup

    from sb3_uav.cli_args import VALIDATION_EVAL_SEED

    setup = TuningSetup(algo="ddpg")
    assert setup.eval_seed == VALIDATION_EVAL_SEED
    assert setup.to_dict()["eval_seed"] == VALIDATION_EVAL_SEED
    # A study of before the default (seed 0, stored without the key) keeps its settings.
    assert "eval_seed" not in TuningSetup(algo="ddpg", eval_seed=0).to_dict()


def test_a_study_made_on_seed_0_says_how_to_resume_it(tmp_path):
    storage = sqlite(tmp_path)
    new_study(tmp_path, small_setup("ddpg", eval_seed=0), storage=storage)
    with pytest.raises(ValueError, match=r"eval_seed differ.*pass --eval-seed 0 to resume it"):
        new_study(tmp_path, small_setup("ddpg"), storage=storage)
    new_study(tmp_path, small_setup("ddpg", eval_seed=0), storage=storage)


def test_a_studys_trials_dataframe_works(tmp_path):
    """Issue 30.6: Optuna's trials_dataframe() needs pandas, which the tuning extra installs."""
    study = new_study(tmp_path, small_setup("ddpg"))
    study.optimize(lambda trial: trial.suggest_float("x", 0.0, 1.0), n_trials=2)
    frame = study.trials_dataframe()
    # The study names its metric: the value column is named by it.
    assert len(frame) == 2 and "value_held-out return" in frame.columns
    assert list(frame["params_x"]) == [trial.params["x"] for trial in study.trials]
