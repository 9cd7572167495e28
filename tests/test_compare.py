"""``sb3-uav compare``: paired differences checked by hand, the order, the outputs, the
bracketed scenarios, the refusal of pairs on other layouts and every usage error (exit 2,
before any evaluation)."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
import yaml

from sb3_uav.cli import commands as cli

TINY = ["--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5"]
QUICK = ["compare", "--episodes", "3", *TINY]


def run(capsys, *argv: str) -> tuple[str, str]:
    assert cli.main([*QUICK, *argv]) == 0
    captured = capsys.readouterr()
    return captured.out, captured.err


def run_json(capsys, *argv: str) -> dict:
    out, _ = run(capsys, *argv, "--json")
    return json.loads(out)


def usage_error(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*QUICK, *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    # Refused before the first evaluation: no progress line.
    assert "compare: " not in err.replace("sb3-uav compare: error", "")
    return err.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """A tiny DDPG model trained in the TINY scenario, with its NAME.yaml."""
    folder = tmp_path_factory.mktemp("model")
    hyperparams = folder / "fast.yaml"
    hyperparams.write_text(yaml.safe_dump({"learning_starts": 10, "batch_size": 8}))
    argv = [
        "train", "--algo", "ddpg", "--env-steps", "50", "--n-envs", "1", "--eval-freq", "0",
        "--no-progress", "--hyperparams", str(hyperparams), *TINY, "--out", str(folder / "ddpg"),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    return folder / "ddpg.zip"


def heldout(name: str, seed: int, config):
    from sb3_uav.baselines.heuristics import make_heuristic
    from sb3_uav.evaluation import evaluate_on_heldout

    policy = make_heuristic(name, config, seed=seed)
    return evaluate_on_heldout(policy, config, n_episodes=3, seed=seed)


def test_auction_against_itself_differs_by_exactly_zero(capsys):
    data = run_json(capsys, "--entry", "auction", "--pair", "auction:auction")
    (pair,) = data["pairs"]
    assert (pair["a"], pair["b"]) == ("auction", "auction")
    for metric in ("episode_return", "mean_aoi", "mean_energy"):
        assert pair["sets"]["test"][metric] == {"mean": 0.0, "ci95": 0.0}
    assert pair["sets"]["test"]["n_episodes"] == 3


def test_random_minus_greedy_is_the_difference_of_two_evaluations(capsys):
    from sb3_uav.envs.config import UAVAoIConfig

    from sb3_uav.evaluation import confidence_half_width

    data = run_json(
        capsys, "--entry", "random", "--entry", "greedy", "--pair", "random:greedy",
        "--layouts", "test", "--layouts", "fresh=2",
    )  # fmt: skip
    config = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
    assert data["layouts"] == {"test": 0, "fresh": 2}
    for name, seed in (("test", 0), ("fresh", 2)):
        random, greedy = heldout("random", seed, config), heldout("greedy", seed, config)
        pair = data["pairs"][0]["sets"][name]
        for metric in ("episode_return", "mean_aoi"):
            difference = getattr(random, metric) - getattr(greedy, metric)
            assert pair[metric]["mean"] == pytest.approx(np.mean(difference), abs=1e-12)
            assert pair[metric]["ci95"] == pytest.approx(confidence_half_width(difference))
        entries = {entry["name"]: entry["sets"][name] for entry in data["entries"]}
        assert entries["greedy"]["episode_return"]["mean"] == pytest.approx(
            float(np.mean(greedy.episode_return))
        )


def test_entries_are_sorted_by_return_on_the_first_layout_set(capsys):
    argv = ["--entry", "random", "--entry", "auction", "--entry", "greedy"]
    data = run_json(capsys, *argv)
    returns = [entry["sets"]["test"]["episode_return"]["mean"] for entry in data["entries"]]
    assert returns == sorted(returns, reverse=True)
    out, _ = run(capsys, *argv)
    rows = [line.split(" | ")[0].strip("| ") for line in out.splitlines() if " (1) " in line]
    assert rows == [f"{entry['name']} (1)" for entry in data["entries"]]
    assert "| entry (models) | test: return | test: mean AoI |" in out


def test_a_source_used_by_several_entries_is_evaluated_once(capsys):
    # observed_sensors=2 is the default: the same scenario, so the same evaluation.
    _, err = run(
        capsys, "--entry", "auction", "--entry", "a2=auction[observed_sensors=2]",
        "--entry", "both=auction,greedy", "--pair", "a2:auction",
    )  # fmt: skip
    progress = [line for line in err.splitlines() if line.startswith("compare: ")]
    assert len(progress) == 2, progress
    assert any("greedy on test (seed 0, 3 layouts)" in line for line in progress)


def test_csv_and_json_outputs(capsys, tmp_path):
    out = tmp_path / "cmp"
    argv = ["--entry", "auction", "--entry", "g=greedy,random", "--pair", "g:auction"]
    data = run_json(
        capsys, *argv, "--layouts", "test", "--layouts", "validation", "--out", str(out)
    )
    assert sorted(path.name for path in out.iterdir()) == ["entries.csv", "models.csv", "pairs.csv"]
    entries = list(csv.DictReader((out / "entries.csv").open()))
    assert [(row["entry"], row["layouts"]) for row in entries] == [
        (entry["name"], name) for entry in data["entries"] for name in ("test", "validation")
    ]
    by_entry = {(row["entry"], row["layouts"]): row for row in entries}
    for entry in data["entries"]:
        row = by_entry[entry["name"], "validation"]
        assert row["eval_seed"] == "1" and row["n_episodes"] == "3"
        expected = entry["sets"]["validation"]["episode_return"]
        assert float(row["episode_return"]) == pytest.approx(expected["mean"])
        assert float(row["episode_return_ci95"]) == pytest.approx(expected["ci95"])
    assert (
        by_entry["g", "test"]["models"] == "2" and by_entry["g", "test"]["specs"] == "greedy random"
    )
    models = list(csv.DictReader((out / "models.csv").open()))
    assert {(row["entry"], row["model"]) for row in models} == {
        ("auction", "auction"), ("g", "greedy"), ("g", "random"),
    }  # fmt: skip
    pairs = list(csv.DictReader((out / "pairs.csv").open()))
    assert [(row["a"], row["b"], row["layouts"]) for row in pairs] == [
        ("g", "auction", "test"), ("g", "auction", "validation"),
    ]  # fmt: skip
    pair = data["pairs"][0]["sets"]["test"]
    assert float(pairs[0]["mean_aoi_diff"]) == pytest.approx(pair["mean_aoi"]["mean"])
    assert set(data) >= {"entries", "pairs", "layouts"}
    # An entry's value on a layout is the mean over its models.
    models_test = {
        row["model"]: float(row["episode_return"]) for row in models if row["layouts"] == "test"
    }
    g = next(entry for entry in data["entries"] if entry["name"] == "g")
    assert g["sets"]["test"]["episode_return"]["mean"] == pytest.approx(
        (models_test["greedy"] + models_test["random"]) / 2
    )
    # The folder now holds files: refused without --overwrite, written with it.
    assert "the folder is not empty" in usage_error(capsys, "--entry", "auction", "--out", str(out))
    run(capsys, "--entry", "auction", "--out", str(out), "--overwrite")
    assert len(list(csv.DictReader((out / "entries.csv").open()))) == 1


def test_bracketed_scenario_changes(capsys):
    from sb3_uav.analysis.compare import parse_entry, parse_heuristic

    assert parse_entry("x=planner-local[observed_sensors=3,observed_uavs=1],auction") == (
        "x", ["planner-local[observed_sensors=3,observed_uavs=1]", "auction"],
    )  # fmt: skip
    bare = "planner-local[observed_sensors=3]"
    assert parse_entry(bare) == (bare, [bare])
    assert parse_heuristic("planner-local[observed_sensors=10, observed_uavs=4]") == (
        "planner-local", ["observed_sensors=10", "observed_uavs=4"],
    )  # fmt: skip
    assert parse_heuristic("models/a.zip") is None
    data = run_json(
        capsys, "--entry", "auction[observed_sensors=3,observed_uavs=1]", "--entry", "auction",
        "--pair", "auction[observed_sensors=3,observed_uavs=1]:auction",
    )  # fmt: skip
    scenarios = {entry["name"]: entry["scenario"] for entry in data["entries"]}
    changed = scenarios["auction[observed_sensors=3,observed_uavs=1]"]
    assert (changed["observed_sensors"], changed["observed_uavs"]) == (3, 1)
    assert (changed["num_uavs"], changed["num_sensors"]) == (2, 3)  # the --set scenario
    assert (scenarios["auction"]["observed_sensors"], scenarios["auction"]["observed_uavs"]) == (
        2,
        2,
    )
    message = usage_error(capsys, "--entry", "a=auction[observed_sensor=3]")
    assert "unknown UAVAoIConfig field 'observed_sensor'; did you mean observed_sensors" in message
    assert "--entry a: auction[observed_sensor=3]" in message
    assert "is not a valid int" in usage_error(capsys, "--entry", "a=auction[num_uavs=x]")
    assert "FIELD=VALUE" in usage_error(capsys, "--entry", "a=auction[num_uavs]")


def test_entries_on_other_layouts_are_not_paired(capsys, model):
    message = usage_error(
        capsys, "--entry", "a=auction", "--entry", "b=auction[num_uavs=3]", "--pair", "a:b"
    )
    assert (
        "--pair a:b: the two are evaluated in scenarios that differ in num_uavs 2 against 3"
        in message
    )
    # The model runs in its own training scenario (the TINY one); the default scenario differs.
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["compare", "--entry", f"m={model}", "--entry", "auction", "--pair", "m:auction"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "num_uavs 2 against 5" in err and "num_sensors 3 against 10" in err
    mixed = usage_error(capsys, "--entry", "a=auction,greedy[episode_length=6]")
    assert "episode_length 5 against 6" in mixed and "their mean per layout means nothing" in mixed


def test_a_model_in_its_own_scenario_against_a_heuristic(capsys, model):
    from sb3_uav.envs.config import UAVAoIConfig

    from sb3_uav.evaluation import evaluate_on_heldout
    from sb3_uav.learners.model_files import load_model

    data = run_json(capsys, "--entry", f"m={model}", "--entry", "greedy", "--pair", "m:greedy")
    policy, _, config = load_model(model)
    assert config == UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
    result = evaluate_on_heldout(policy, config, n_episodes=3, seed=0, trained_config=config)
    greedy = heldout("greedy", 0, config)
    pair = data["pairs"][0]["sets"]["test"]["episode_return"]
    assert pair["mean"] == pytest.approx(
        float(np.mean(result.episode_return - greedy.episode_return))
    )
    entry = next(entry for entry in data["entries"] if entry["name"] == "m")
    assert entry["models"] == [str(model)]


def test_the_models_of_a_glob_are_the_seeds_of_one_entry(capsys, model, tmp_path):
    for seed in (0, 1):
        shutil.copy(model, tmp_path / f"m_seed{seed}.zip")
        shutil.copy(model.with_suffix(".yaml"), tmp_path / f"m_seed{seed}.yaml")
    data = run_json(capsys, "--entry", f"m={tmp_path}/m_seed*.zip", "--entry", f"one={model}")
    entries = {entry["name"]: entry for entry in data["entries"]}
    assert entries["m"]["models"] == [str(tmp_path / "m_seed0.zip"), str(tmp_path / "m_seed1.zip")]
    # The same weights: the mean over the two is the model's own value.
    assert entries["m"]["sets"]["test"] == entries["one"]["sets"]["test"]


def test_rank_correlation(capsys):
    from scipy import stats

    data = run_json(capsys, "--entry", "h=random,greedy,auction", "--rank", "h=1,2,3")
    (rank,) = data["ranks"]
    evaluated = rank["sets"]["test"]["evaluated"]
    assert len(evaluated) == 3
    assert rank["sets"]["test"]["spearman"] == pytest.approx(
        stats.spearmanr([1, 2, 3], evaluated)[0]
    )
    assert "2 scores for 3 models" in usage_error(
        capsys, "--entry", "h=random,greedy,auction", "--rank", "h=1,2"
    )
    assert "are not numbers" in usage_error(
        capsys, "--entry", "h=random,greedy,auction", "--rank", "h=1,x,3"
    )
    assert "of an entry" in usage_error(capsys, "--entry", "auction", "--rank", "nobody=1,2,3")


def test_a_failure_during_evaluation_is_one_line_and_exit_1(capsys, monkeypatch):
    import sb3_uav.evaluation

    def broken(*args, **kwargs):
        raise RuntimeError("mat1 and mat2 shapes cannot be multiplied\n(3x4 and 5x6)")

    monkeypatch.setattr(sb3_uav.evaluation, "evaluate_on_heldout", broken)
    assert cli.main([*QUICK, "--entry", "auction"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "sb3-uav compare: error: evaluation failed: RuntimeError: mat1 and mat2 shapes cannot be "
        "multiplied (3x4 and 5x6)"
    ]


def _best_without_record(model, tmp_path):
    path = tmp_path / "run_best.zip"
    shutil.copy(model, path)
    return ["--entry", f"m={path}"]


def _truncated(model, tmp_path):
    path = tmp_path / "cut.zip"
    data = model.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return ["--entry", f"m={path}"]


def _mislabelled(model, tmp_path):
    path = tmp_path / "other.zip"
    shutil.copy(model, path)
    record = yaml.safe_load(model.with_suffix(".yaml").read_text())
    (tmp_path / "other.yaml").write_text(yaml.safe_dump({**record, "algo": "cadtc"}))
    return ["--entry", f"m={path}"]


def _out_file(model, tmp_path):
    path = tmp_path / "file.csv"
    path.write_text("x")
    return ["--entry", "auction", "--out", str(path)]


ERRORS = {
    "missing model": (
        lambda model, tmp: ["--entry", f"m={tmp}/nothing.zip"],
        "nothing.zip: there is no model file there",
    ),
    "glob matching nothing": (
        lambda model, tmp: ["--entry", f"m={tmp}/seed*.zip"],
        "matches no model file",
    ),
    "unknown heuristic": (
        lambda model, tmp: ["--entry", "auctoin"],
        "'auctoin' is no heuristic",
    ),
    "unknown heuristic, suggested": (
        lambda model, tmp: ["--entry", "a=planer"],
        "did you mean planner?",
    ),
    "pair of an unknown entry": (
        lambda model, tmp: ["--entry", "auction", "--pair", "auction:greedy"],
        "--pair auction:greedy: 'greedy' is no entry",
    ),
    "pair without a colon": (
        lambda model, tmp: ["--entry", "auction", "--pair", "auction"],
        "--pair takes A:B",
    ),
    "zero episodes": (
        lambda model, tmp: ["--entry", "auction", "--episodes", "0"],
        "argument --episodes: must be an integer >= 1, got 0",
    ),
    "out is a file": (_out_file, "it is a file"),
    "entry name twice": (
        lambda model, tmp: ["--entry", "a=auction", "--entry", "a=greedy"],
        "--entry a: the name is given twice",
    ),
    "entry shadows a heuristic": (
        lambda model, tmp: ["--entry", "auction=greedy"],
        "'auction' is the name of a heuristic but this entry is greedy",
    ),
    "best zip without its yaml": (_best_without_record, "neither run_best.yaml nor run.yaml"),
    "truncated zip": (_truncated, "the zip is truncated"),
    "zip of another learner": (_mislabelled, "does not load"),
    "layout set twice": (
        lambda model, tmp: ["--entry", "auction", "--layouts", "a=3", "--layouts", "a=4"],
        "the set 'a' is given twice",
    ),
    "test re-seeded": (
        lambda model, tmp: ["--entry", "auction", "--layouts", "test=5"],
        "test is the layout set of evaluation seed 0 everywhere",
    ),
    "a model twice in one entry": (
        lambda model, tmp: ["--entry", f"m={model},{model}"],
        "ddpg.zip is given twice",
    ),
    "out not writable": (
        lambda model, tmp: ["--entry", "auction", "--out", "/proc/compare-out"],
        "--out /proc/compare-out: ",
    ),
    "empty entry name": (
        lambda model, tmp: ["--entry", "=auction"],
        "the name before '=' is empty",
    ),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_usage_errors_are_one_line_exit_2_before_any_evaluation(case, capsys, model, tmp_path):
    make_argv, expected = ERRORS[case]
    message = usage_error(capsys, *make_argv(model, tmp_path))
    assert message.startswith("sb3-uav compare: error: ")
    assert expected in message, message


def test_compare_has_torch_threads_defaulting_to_one(capsys):
    with pytest.raises(SystemExit):
        cli.main(["compare", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--torch-threads N" in text and "(default 1: one per process" in text
