"""The benchmark engine and its figures: Pareto and hypervolume arithmetic, presets, an
end-to-end run of a tiny preset, resume without retraining, and replotting from the CSVs."""

from __future__ import annotations

import ast
import csv
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY_PRESET, usage_error
from sb3_uav.envs import UAVAoIConfig

from sb3_uav import benchmark
from sb3_uav.analysis import plot_data
from sb3_uav.benchmark import (
    FIGURES,
    BenchmarkError,
    BenchmarkPreset,
    load_preset,
    load_results,
    override_preset,
    runner,
)
from sb3_uav.cli import commands as cli
from sb3_uav.training.run import TrainingRun

OUTPUTS = ("results.csv", "curves.csv", "episodes.csv", "table.md", "preset.yaml", *FIGURES)

TINY = TINY_PRESET


def write_preset(tmp_path, **changes) -> str:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY, **changes}))
    return str(path)


def read_rows(path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


# --------------------------------------------------------------- the package


def test_the_package_layers_import_only_those_below_and_no_private_name():
    # workers <- trained <- preset <- report <- checks <- runner <- grid <- command <-
    # __init__: no cycle, nothing private shared.
    layers = ["workers", "trained", "preset", "report", "checks", "runner", "grid", "command"]
    folder = Path(benchmark.__file__).parent
    for index, layer in enumerate(layers):
        tree = ast.parse((folder / f"{layer}.py").read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "sb3_uav.benchmark"
            ):
                imported = node.module.removeprefix("sb3_uav.benchmark.")
                assert imported in layers[:index], f"{layer} imports {node.module}"
                assert not [a.name for a in node.names if a.name.startswith("_")], layer
    # Every name the package exports exists, and what code imported from the old module
    # still comes from the package.
    assert all(hasattr(benchmark, name) for name in benchmark.__all__)
    assert {"Job", "run", "run_job", "run_benchmark", "load_results", "markdown_table"} <= set(
        benchmark.__all__
    )


ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "docs" / "benchmark-data"


def test_the_results_notebook_reads_the_shipped_tables():
    notebook = json.loads((ROOT / "notebooks" / "results.ipynb").read_text(encoding="utf-8"))
    code = "".join("".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code")
    assert 'RESULTS = Path(os.environ.get("SB3_UAV_RESULTS", "../docs/benchmark-data"))' in code
    assert (SHIPPED / "README.md").is_file()
    if (SHIPPED / "results.csv").exists():
        loaded = load_results(SHIPPED)
        assert loaded.results and loaded.episodes and loaded.methods


def test_git_does_not_ignore_the_shipped_tables():
    # `.gitignore` ignores every results/ folder; the shipped tables must stay versioned.
    names = [str(SHIPPED / name) for name in ("results.csv", "curves.csv", "preset.yaml")]
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *names], cwd=ROOT, capture_output=True, text=True
    )
    if ignored.returncode == 128:
        pytest.skip(f"not a git checkout: {ignored.stderr.strip()}")
    assert ignored.returncode == 1 and ignored.stdout == "", ignored.stdout


def test_git_does_not_ignore_the_shipped_models():
    # `.gitignore` ignores every models/ folder but the shipped ones, at any depth of
    # docs/benchmark-data (a fig4/learners/models/ once went unversioned).
    names = sorted(str(path) for path in SHIPPED.rglob("*") if path.parent.name == "models")
    assert names, "docs/benchmark-data ships no models/ folder"
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *names], cwd=ROOT, capture_output=True, text=True
    )
    if ignored.returncode == 128:
        pytest.skip(f"not a git checkout: {ignored.stderr.strip()}")
    assert ignored.returncode == 1 and ignored.stdout == "", ignored.stdout


# --------------------------------------------------------------- Pareto and hypervolume


def test_non_dominated_on_hand_made_points():
    points = np.array(
        [
            [1.0, 3.0],  # front
            [2.0, 2.0],  # front
            [3.0, 1.0],  # front
            [3.0, 3.0],  # dominated by (2, 2)
            [2.0, 2.0],  # a duplicate of a front point: neither dominates the other
            [1.0, 4.0],  # dominated by (1, 3): equal in one objective, worse in the other
        ]
    )
    assert plot_data.non_dominated(points).tolist() == [True, True, True, False, True, False]
    assert plot_data.non_dominated(np.array([[5.0, 5.0]])).tolist() == [True]


def test_hypervolume_of_a_staircase():
    # Reference (4, 4); rectangles from x = 1, 2, 3 to the next x: 1*1 + 1*2 + 1*3 = 6.
    front = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]]
    assert plot_data.hypervolume_2d(np.array(front), (4.0, 4.0)) == pytest.approx(6.0)
    # Order, dominated points and duplicates change nothing.
    messy = [[3.0, 1.0], [3.0, 3.0], [1.0, 3.0], [2.0, 2.0], [2.0, 2.0], [3.5, 3.5]]
    assert plot_data.hypervolume_2d(np.array(messy), (4.0, 4.0)) == pytest.approx(6.0)
    # A single point: the rectangle to the reference.
    assert plot_data.hypervolume_2d(np.array([[1.0, 2.0]]), (4.0, 5.0)) == pytest.approx(9.0)
    # Points not strictly inside the reference add nothing.
    assert plot_data.hypervolume_2d(np.array([[4.0, 1.0], [5.0, 0.0]]), (4.0, 4.0)) == 0.0
    assert plot_data.hypervolume_2d(np.zeros((0, 2)), (4.0, 4.0)) == 0.0


def test_normalised_hypervolume_bounds():
    config = UAVAoIConfig()
    ideal, worst = plot_data.objective_bounds(config)
    # T = 25: the AoI after slot t without any upload is 1 + t, mean 1 + 26 / 2 = 14 slots.
    assert worst.tolist() == [14.0, 1.0]
    assert ideal == pytest.approx([1.0, 1.0 / (1.0 + 3.0 * 0.2**2)])
    reference = plot_data.hypervolume_reference(config)
    assert reference == pytest.approx(worst + 0.1 * (worst - ideal))
    # The ideal point dominates the whole box; the worst corner only the 10% margin: 0.01/1.21.
    assert plot_data.normalised_hypervolume(ideal[None], config) == pytest.approx(1.0)
    assert plot_data.normalised_hypervolume(worst[None], config) == pytest.approx(0.01 / 1.21)
    # Half-way in both objectives: (1.1 - 0.5)^2 / 1.21.
    middle = (ideal + worst) / 2
    assert plot_data.normalised_hypervolume(middle[None], config) == pytest.approx(0.36 / 1.21)


def test_aggregate_averages_each_layout_over_seeds():
    rows = []
    # Two seeds on the same two layouts; AoI values per (seed, layout).
    for seed, values in ((0, (2.0, 4.0)), (1, (4.0, 6.0))):
        for episode, aoi in enumerate(values):
            rows.append(
                {
                    "method": "m",
                    "aoi_weight": 0.5,
                    "seed": seed,
                    "episode": episode,
                    "mean_aoi": aoi,
                    "mean_energy": 1.0,
                    "collisions": 0.0,
                    "episode_return": -1.0,
                    "served": 0.0,
                }
            )
    (row,) = plot_data.aggregate(rows)
    assert row["n_seeds"] == 2
    # Per layout: (2 + 4) / 2 = 3 and (4 + 6) / 2 = 5 -> mean 4, s = sqrt(2), t_{0.975, 1} = 12.706.
    assert row["mean_aoi"] == pytest.approx(4.0)
    assert row["mean_aoi_ci95"] == pytest.approx(12.7062 * math.sqrt(2.0) / math.sqrt(2.0), 1e-4)
    # Seed means 3 and 5: the same numbers over seeds.
    assert row["mean_aoi_seed_ci95"] == pytest.approx(12.7062, 1e-4)
    assert row["mean_energy_ci95"] == 0.0


def test_hypervolumes_per_method_and_front():
    config = UAVAoIConfig(episode_length=9)  # worst AoI 1 + 10 / 2 = 6
    ideal, worst = plot_data.objective_bounds(config)
    assert worst.tolist() == [6.0, 1.0]
    aggregated = [
        {"method": "a", "aoi_weight": 0.0, "mean_aoi": 1.0, "mean_energy": ideal[1]},
        {"method": "a", "aoi_weight": 1.0, "mean_aoi": 6.0, "mean_energy": 1.0},
    ]
    (volume,) = plot_data.hypervolumes(aggregated, config)
    assert volume["hypervolume"] == pytest.approx(1.0)
    assert volume["front_aoi_weights"] == [0.0]
    assert volume["seed_hypervolumes"] == []


def test_a_collapsed_policy_outscores_auction_by_its_energy_and_the_table_says_why():
    """Issue 30.11: a DDPG that hovers (AoI 13.04, energy near C_min) scores 0.157, above
    auction; the measure is right as defined (neither dominates the other), and a policy
    dominated on both objectives scores lower. The table's note says which and why."""
    config = UAVAoIConfig()
    points = {"collapsed": (13.04, 0.8935), "auction": (6.309, 0.9966), "worse": (7.0, 0.999)}
    aggregated = [
        {"method": method, "aoi_weight": 0.5, "mean_aoi": aoi, "mean_energy": energy}
        for method, (aoi, energy) in points.items()
    ]
    volumes = plot_data.hypervolumes(aggregated, config)
    score = {volume["method"]: volume["hypervolume"] for volume in volumes}
    assert score["collapsed"] == pytest.approx(0.157, abs=5e-4)
    assert score["collapsed"] > score["auction"] > score["worse"]
    # 0.01 C_max of energy weighs as much as 1.21 slots of AoI: 13 slots over 0.107 C_max.
    assert plot_data.aoi_per_energy(config) / 100 == pytest.approx(1.2133, abs=1e-4)
    (inversion,) = plot_data.hypervolume_inversions(volumes, aggregated)
    assert inversion["method"] == "collapsed" and inversion["best_aoi"] == 13.04
    assert [row["method"] for row in inversion["above"]] == ["auction", "worse"]
    # The shipped Fig. 4: the note names the tuned DDPG, whose hovering point is at lambda 0.
    table = benchmark.markdown_table(load_results(SHIPPED / "fig4"))
    assert "A higher hypervolume is not a better AoI. The measure is Pareto-compliant" in table
    assert "0.01 C_max of energy weighs as much as 1.21 slots of mean AoI" in table
    assert (
        "- ddpg-tuned (0.5653: best mean AoI 6.899, lowest energy 0.8935) scores above "
        "cadtc-warm (0.1792: 6.014, 0.9782), auction (0.0755: 6.309, 0.9966), auction-joint "
        "(0.0688: 6.337, 0.9978), whose best AoI is lower"
    ) in table


# --------------------------------------------------------------- presets


def test_builtin_presets():
    quick, paper = load_preset("quick"), load_preset("paper")
    assert quick.small_budget and not paper.small_budget
    assert paper.env_steps == 50_000 * 25
    assert paper.aoi_weights == pytest.approx(np.linspace(0.0, 1.0, 11))
    assert len(paper.seeds) > 1
    # The authors' regime: 32 copies, the learners' default one update per joint episode.
    assert paper.n_envs == 32 and paper.base_config.reward_mode == "difference"
    assert set(paper.learners) == {"cadtc", "cadtc-nosc", "ddpg", "maddpg"}
    assert set(quick.learners) == {"cadtc", "cadtc-nosc", "ddpg", "td3", "maddpg", "matd3"}
    for preset in (quick, paper):
        assert set(preset.heuristics) == {"random", "greedy", "auction"}
        assert preset.curve_aoi_weight == 0.5


def test_equal_env_step_budgets(tmp_path):
    preset = load_preset(write_preset(tmp_path))
    assert preset.name == "tiny"
    assert preset.timesteps_per_env_step("ddpg") == 2  # N = 2 agent transitions per env step
    assert preset.timesteps_per_env_step("maddpg") == 1  # one joint transition
    assert preset.learner_hyperparams("ddpg")["learning_starts"] == 40
    assert preset.learner_hyperparams("maddpg")["learning_starts"] == 20
    ddpg, maddpg = (benchmark.Job(m, "learner", 0.5, 0) for m in ("ddpg", "maddpg"))
    assert preset.settings(ddpg)["timesteps"] == 120
    assert preset.settings(maddpg)["timesteps"] == 60
    assert preset.settings(ddpg)["scenario"]["aoi_weight"] == 0.5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"learners": ["ppo"]}, "unknown learners"),
        ({"heuristics": ["oracle"]}, "unknown heuristics"),
        ({"aoi_weights": [0.5, 1.5]}, "aoi_weight must be in"),
        ({"aoi_weights": [0.5, 0.5]}, "distinct"),
        ({"seeds": [-1]}, "training seed"),
        ({"env_steps": 0}, "env_steps must be an integer >= 1"),
        ({"colour": "red"}, "unknown keys ['colour']"),
        ({"scenario": {"num_uavs": 0}}, "num_uavs"),
        ({"scenario": {"aoi_weight": 0.3}}, "without aoi_weight"),
        ({"hyperparams": {"ppo": {}}}, "hyperparams must map"),
        ({"base": "slow"}, "not a built-in preset"),
    ],
)
def test_bad_presets_raise_clear_errors(tmp_path, changes, message):
    with pytest.raises(BenchmarkError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_preset(write_preset(tmp_path, **changes))


def test_preset_round_trip():
    preset = load_preset("quick")
    assert BenchmarkPreset.from_dict("quick", preset.to_dict()) == preset


def test_a_benchmarks_preset_record_reruns_as_it_is(tmp_path):
    # OUT/preset.yaml holds the name too; as --preset it names the preset, not the file stem.
    quick = load_preset("quick")
    record = tmp_path / "preset.yaml"
    record.write_text(yaml.safe_dump({"name": quick.name, **quick.to_dict()}))
    assert load_preset(record) == quick
    record.write_text(yaml.safe_dump({"name": "", **quick.to_dict()}))
    with pytest.raises(BenchmarkError, match="name must be a non-empty string"):
        load_preset(record)


# --------------------------------------------------------------- overrides


def test_each_override_changes_the_preset_and_is_recorded():
    paper = load_preset("paper")
    assert paper.overrides == {} and "overridden" not in paper.budget_line()

    shorter = override_preset(paper, episodes=2000)
    assert shorter.env_steps == 2000 * 25 and shorter.small_budget
    assert shorter.overrides == {
        "episodes": {"value": 2000, "preset": 50_000},
        "small_budget": {"value": True, "preset": False},
    }
    assert "overridden: --episodes 2,000 (preset paper: 50,000; small budget)" in (
        shorter.budget_line()
    )
    assert shorter.budget_line().startswith("50,000 env steps (2,000 episodes of 25)")

    seeds = override_preset(paper, seeds=[0, 1])
    assert seeds.seeds == (0, 1)
    assert seeds.overrides == {"seeds": {"value": [0, 1], "preset": [0, 1, 2]}}
    assert "--seeds 0 1 (preset paper: 0 1 2)" in seeds.budget_line()
    assert [job.seed for job in seeds.jobs()] == [0, 1] * (7 * 11)

    weights = override_preset(paper, aoi_weights=[0.5])
    assert weights.aoi_weights == (0.5,) and weights.curve_aoi_weight == 0.5
    assert set(weights.overrides) == {"aoi_weights"}
    # Fig. 3's lambda 0.5 is not in the grid: the closest, the smaller on a tie (0.2 and 0.8
    # are both 0.3 away), takes its place.
    moved = override_preset(paper, aoi_weights=[0.8, 0.2])
    assert moved.curve_aoi_weight == 0.2
    assert moved.overrides["curve_aoi_weight"] == {"value": 0.2, "preset": 0.5}
    assert "Fig. 3 at λ = 0.2 (preset paper: 0.5" in moved.budget_line()
    assert override_preset(paper, aoi_weights=[0, 1]).aoi_weights == (0.0, 1.0)

    methods = override_preset(paper, learners=["cadtc", "ddpg"], heuristics=["auction"])
    assert [(job.method, job.kind) for job in methods.jobs()][:: 11 * 3] == [
        ("cadtc", "learner"),
        ("ddpg", "learner"),
        ("auction", "heuristic"),
    ]
    no_heuristic = override_preset(paper, heuristics=[])
    assert no_heuristic.heuristics == () and len(no_heuristic.jobs()) == 4 * 11 * 3
    # Checked together: no learner is fine once a heuristic is given, even from a preset
    # without heuristics.
    only = override_preset(no_heuristic, learners=[], heuristics=["auction"])
    assert {job.method for job in only.jobs()} == {"auction"}

    copies = override_preset(paper, n_envs=4)
    assert copies.settings(copies.jobs()[0])["n_envs"] == 4
    assert "--n-envs 4 (preset paper: 32)" in copies.budget_line()

    # A value equal to the preset's overrides nothing; all at once: every one recorded, and
    # the resolved preset (as written to OUT/preset.yaml) keeps them.
    assert override_preset(paper, seeds=[0, 1, 2], n_envs=32) == paper
    every = override_preset(
        paper, episodes=2000, seeds=[0, 1], aoi_weights=[0.5], learners=["cadtc"], n_envs=8
    )
    assert set(every.overrides) == {
        "episodes",
        "small_budget",
        "seeds",
        "aoi_weights",
        "learners",
        "n_envs",
    }
    assert BenchmarkPreset.from_dict("paper", yaml.safe_load(yaml.safe_dump(every.to_dict()))) == (
        every
    )
    # Overriding an overridden preset keeps the value of the preset as written.
    again = override_preset(shorter, episodes=100)
    assert again.overrides["episodes"] == {"value": 100, "preset": 50_000}
    # The quick preset is a small budget already: more episodes do not make it a full one.
    longer = override_preset(load_preset("quick"), episodes=1000)
    assert longer.small_budget and set(longer.overrides) == {"episodes"}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"episodes": 0}, "--episodes: the number of episodes must be an integer >= 1, got 0"),
        ({"episodes": 2.5}, "--episodes: the number of episodes must be an integer"),
        ({"seeds": [-1]}, "--seeds: preset 'paper': training seed must be in"),
        ({"seeds": [0, 0]}, "--seeds: preset 'paper': seeds must be distinct"),
        ({"seeds": []}, "--seeds: preset 'paper': seeds must be distinct integers, at least one"),
        ({"aoi_weights": [0.5, 1.5]}, "--aoi-weights: preset 'paper': every aoi_weight must be"),
        ({"aoi_weights": [0.5, 0.5]}, "--aoi-weights: preset 'paper': aoi_weights must be"),
        ({"learners": ["ppo"]}, "--learners: preset 'paper': unknown learners ['ppo']"),
        ({"learners": ["ddpg", "ddpg"]}, "--learners: preset 'paper': learners lists a method"),
        ({"heuristics": ["oracle"]}, "--heuristics: preset 'paper': unknown heuristics"),
        (
            {"learners": [], "heuristics": []},
            "--learners, --heuristics: preset 'paper': no learner, heuristic or model to run",
        ),
        ({"n_envs": 0}, "--n-envs: preset 'paper': n_envs must be an integer >= 1, got 0"),
    ],
)
def test_bad_overrides_raise_clear_errors(changes, message):
    with pytest.raises(BenchmarkError, match=message.replace("[", r"\[").replace("]", r"\]")):
        override_preset(load_preset("paper"), **changes)


def test_cli_usage_errors(tmp_path, capsys):
    for argv, message in (
        (["--preset", "nope"], "unknown preset 'nope'"),
        (["--replot", "--out", str(tmp_path)], "not a benchmark output folder"),
        (["--jobs", "0"], "must be an integer >= 1"),
        (["--episodes", "0"], "argument --episodes: must be an integer >= 1, got 0"),
        (["--episodes", "many"], "argument --episodes: must be an integer, got 'many'"),
        (["--seeds"], "argument --seeds: expected at least one argument"),
        (["--seeds", "0", "x"], "argument --seeds: must be an integer, got 'x'"),
        (["--aoi-weights", "half"], "argument --aoi-weights: invalid float value: 'half'"),
        (["--aoi-weights", "1.5"], "--aoi-weights: preset 'quick': every aoi_weight must be"),
        (["--learners", "ppo"], "--learners: preset 'quick': unknown learners ['ppo']"),
        (["--learners", "--heuristics"], "--learners, --heuristics: preset 'quick': no learner"),
        (["--n-envs", "0"], "argument --n-envs: must be an integer >= 1, got 0"),
        (["--replot", "--seeds", "1", "--out", str(tmp_path)], "--seeds: no effect with --replot"),
        (["--list-presets", "--episodes", "5"], "--episodes: no effect with --list-presets"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["benchmark", *argv])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err


def test_curve_every_overrides_the_preset_and_says_when_fig3_gets_fewer_than_two_points(
    tmp_path, capsys, monkeypatch
):
    """Issue 30.13: the curve interval from the command line, recorded as an override, and a
    line at the start when the budget leaves fewer than two curve points."""
    from sb3_uav.benchmark import command

    ran = []

    def run_benchmark(preset, out, **kwargs):
        ran.append(preset)
        return runner.BenchmarkSummary(preset.name, 1, 0, 0, 0, {}, 0.0)

    monkeypatch.setattr(command, "run_benchmark", run_benchmark)
    argv = ["benchmark", "--preset", write_preset(tmp_path), "--out", str(tmp_path / "o")]
    assert cli.main([*argv, "--curve-every", "50"]) == 0
    printed = capsys.readouterr().out
    assert ran[-1].curve_every_env_steps == 50
    assert ran[-1].overrides["curve_every_env_steps"] == {"value": 50, "preset": 30}
    assert "overridden: --curve-every 50 (preset tiny: 30)" in printed
    assert (
        "note: 1 learning-curve point per learner run (one every 50 env steps in a budget of "
        "60): Fig. 3 needs two for a curve; --curve-every 30 gives two"
    ) in printed
    assert cli.main([*argv, "--curve-every", "0"]) == 0
    printed = capsys.readouterr().out
    assert "note: no learning-curve points per learner run (curve_every 0, none in a" in printed
    # The preset's own interval gives two points: no line.
    assert cli.main(argv) == 0
    assert "learning-curve point" not in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli.main(["benchmark", "--help"])
    assert "--curve-every ENV_STEPS" in capsys.readouterr().out
    line = usage_error(capsys, ["benchmark", "--replot", "--curve-every", "5", "--out", "x"])
    assert "--curve-every: no effect with --replot, which trains nothing" in line


# --------------------------------------------------------------- end to end


@pytest.mark.slow
def test_benchmark_end_to_end_resume_and_replot(tmp_path, monkeypatch, capsys):
    preset_file = write_preset(tmp_path)
    out = tmp_path / "results"
    argv = ["benchmark", "--preset", preset_file, "--out", str(out), "--no-progress"]
    assert cli.main([*argv, "--jobs", "2"]) == 0
    printed = capsys.readouterr().out
    assert "SMALL BUDGET" in printed and "8 runs done, 0 reused" in printed
    for name in OUTPUTS:
        assert (out / name).stat().st_size > 0, name

    results = read_rows(out / "results.csv")
    assert len(results) == 4 * 2  # (2 learners + 2 heuristics) x 2 lambdas x 1 seed
    by_method = {}
    for row in results:
        by_method.setdefault(row["method"], []).append(row)
        assert int(row["eval_episodes"]) == 4
    assert {int(r["timesteps"]) for r in by_method["ddpg"]} == {120}
    assert {int(r["timesteps"]) for r in by_method["maddpg"]} == {60}
    assert {int(r["env_steps"]) for r in by_method["ddpg"] + by_method["maddpg"]} == {60}
    assert {int(r["timesteps"]) for r in by_method["greedy"]} == {0}
    # Every method saw the same held-out layouts: greedy is deterministic, so its AoI per
    # layout does not depend on lambda (lambda changes the reward, not the dynamics).
    episodes = read_rows(out / "episodes.csv")
    assert len(episodes) == 8 * 4
    greedy = {}
    for row in episodes:
        if row["method"] == "greedy":
            greedy.setdefault(row["aoi_weight"], []).append(row["mean_aoi"])
    assert greedy["0.0"] == greedy["0.5"]
    curves = read_rows(out / "curves.csv")
    # Curve points every 30 env steps of a 60-step budget: 2 per learner run.
    assert sorted(float(r["env_steps"]) for r in curves if r["method"] == "maddpg") == [
        30.0,
        30.0,
        60.0,
        60.0,
    ]
    table = (out / "table.md").read_text()
    assert "| greedy | 0.5 | 1 |" in table and "hypervolume" in table
    assert "Small budget" in table

    # A second run trains nothing and rewrites no run file.
    run_files = sorted((out / "runs").glob("*.json"))
    mtimes = [path.stat().st_mtime_ns for path in run_files]
    calls = []
    original = runner.run_job

    def counting_run_job(*args, **kwargs):
        calls.append(args[1].name)
        return original(*args, **kwargs)

    monkeypatch.setattr(runner, "run_job", counting_run_job)
    assert cli.main([*argv, "--jobs", "1"]) == 0
    assert "0 runs done, 8 reused" in capsys.readouterr().out
    assert calls == []
    assert [path.stat().st_mtime_ns for path in run_files] == mtimes

    # A lost run (a crash before it finished) is the only one redone.
    (out / "runs" / "random_lam0.5_seed0.json").unlink()
    assert cli.main(argv) == 0
    assert calls == ["random_lam0.5_seed0"]
    capsys.readouterr()

    # Other settings in the same folder are refused instead of mixed in.
    other = write_preset(tmp_path, env_steps=90)
    with pytest.raises(SystemExit):
        cli.main(["benchmark", "--preset", other, "--out", str(out), "--no-progress"])
    assert "made with other settings" in capsys.readouterr().err

    # --replot needs only the tables.
    table = (out / "table.md").read_text()
    for name in (*FIGURES, "table.md"):
        (out / name).unlink()
    for path in (out / "runs").rglob("*"):
        if path.is_file():
            path.unlink()
    assert cli.main(["benchmark", "--replot", "--out", str(out)]) == 0
    for name in (*FIGURES, "table.md"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "table.md").read_text() == table

    # Every learning-curve point and learner run has its CPU seconds; tables written before
    # they were recorded load with NaN there and still redraw.
    loaded = load_results(out)
    assert all(r["cpu_seconds"] > 0 for r in loaded.curves)
    learners = [r for r in loaded.results if r["kind"] == "learner"]
    assert all(r["train_cpu_seconds"] > 0 for r in learners)
    for name, column in (("curves.csv", "cpu_seconds"), ("results.csv", "train_cpu_seconds")):
        rows = read_rows(out / name)
        with open(out / name, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=[c for c in rows[0] if c != column])
            writer.writeheader()
            writer.writerows({k: v for k, v in row.items() if k != column} for row in rows)
    old = load_results(out)
    assert all(math.isnan(r["cpu_seconds"]) for r in old.curves)
    assert all(math.isnan(r["train_cpu_seconds"]) for r in old.results)
    assert [r["mean_aoi"] for r in old.curves] == [r["mean_aoi"] for r in loaded.curves]
    assert cli.main(["benchmark", "--replot", "--out", str(out)]) == 0
    assert (out / "table.md").read_text() == table


def test_override_flags_end_to_end(tmp_path, capsys):
    out = tmp_path / "results"
    argv = ["benchmark", "--preset", write_preset(tmp_path), "--out", str(out), "--no-progress"]
    flags = ["--episodes", "3", "--seeds", "1", "--aoi-weights", "1", "--learners", "maddpg"]
    assert cli.main([*argv, *flags, "--heuristics", "greedy", "--n-envs", "2"]) == 0
    printed = capsys.readouterr().out
    (budget,) = [line for line in printed.splitlines() if line.startswith("budget: ")]
    # T = 10 in the tiny scenario: 3 episodes = 30 env steps (the tiny preset has 60 = 6).
    assert budget.startswith("budget: 30 env steps (3 episodes of 10)")
    for part in (
        "--episodes 3 (preset tiny: 6)",
        "--seeds 1 (preset tiny: 0)",
        "--aoi-weights 1 (preset tiny: 0 0.5)",
        "Fig. 3 at λ = 1 (preset tiny: 0.5, not among --aoi-weights)",
        "--learners maddpg (preset tiny: ddpg maddpg)",
        "--heuristics greedy (preset tiny: greedy random)",
        "--n-envs 2 (preset tiny: 1)",
    ):
        assert part in budget, part
    assert "2 runs done, 0 reused" in printed
    resolved = yaml.safe_load((out / "preset.yaml").read_text())
    assert resolved["env_steps"] == 30 and resolved["seeds"] == [1]
    assert resolved["learners"] == ["maddpg"] and resolved["n_envs"] == 2
    assert resolved["overrides"]["episodes"] == {"value": 3, "preset": 6}
    assert sorted(path.name for path in (out / "runs").glob("*.json")) == [
        "greedy_lam1_seed1.json",
        "maddpg_lam1_seed1.json",
    ]
    loaded = load_results(out)
    assert loaded.preset.overrides == resolved["overrides"]
    assert {(r["method"], r["aoi_weight"], r["seed"], r["env_steps"]) for r in loaded.results} == {
        ("maddpg", 1.0, 1, 30),
        ("greedy", 1.0, 1, 0),
    }
    # One learning-curve point (every 30 env steps), drawn at the moved Fig. 3 lambda.
    assert [(r["aoi_weight"], r["env_steps"]) for r in loaded.curves] == [(1.0, 30.0)]
    assert "overridden: --episodes 3" in (out / "table.md").read_text()


def test_a_failing_run_does_not_stop_the_others(tmp_path, monkeypatch, capsys):
    preset_file = write_preset(tmp_path, learners=[], aoi_weights=[0.5])
    original = runner.run_job

    def failing_for_random(preset, job, out, device="cpu"):
        if job.method == "random":
            raise RuntimeError("boom")
        return original(preset, job, out, device)

    monkeypatch.setattr(runner, "run_job", failing_for_random)
    out = tmp_path / "results"
    code = cli.main(["benchmark", "--preset", preset_file, "--out", str(out), "--no-progress"])
    assert code == 1
    printed = capsys.readouterr().out
    assert "FAILED random_lam0.5_seed0: RuntimeError: boom" in printed
    assert [r["method"] for r in read_rows(out / "results.csv")] == ["greedy"]


def test_a_restarted_run_keeps_only_the_curve_points_of_its_checkpoint(tmp_path):
    preset = load_preset(write_preset(tmp_path))
    job = benchmark.Job("ddpg", "learner", 0.5, 0)
    run = TrainingRun(
        algo="ddpg", config=preset.config(0.5), out=tmp_path / "runs" / "models" / job.name
    )
    curve_file = tmp_path / "curve.jsonl"
    points = "".join(f'{{"timesteps": {t}, "summary": {{}}}}\n' for t in (20, 40, 60))

    # No checkpoint: the run starts again from scratch, so every point goes.
    curve_file.write_text(points)
    runner._keep_curve_up_to_checkpoint(curve_file, run)
    assert not curve_file.exists()

    # A checkpoint at 40 timesteps: the points up to it stay, later ones are redone.
    run.checkpoint_dir.mkdir(parents=True)
    per_step = run.config.num_uavs  # checkpoint names count env steps
    (run.checkpoint_dir / f"{run.name}_{40 // per_step}_env_steps.zip").write_bytes(b"")
    curve_file.write_text(points)
    runner._keep_curve_up_to_checkpoint(curve_file, run)
    assert [p["timesteps"] for p in runner._read_curve(curve_file)] == [20, 40]


# --------------------------------------------------------------- trained models


def test_trained_models_are_evaluated_as_a_method_of_their_own(tmp_path, capsys):
    """``models``: files trained elsewhere, one per lambda and seed, evaluated on the
    benchmark's layouts beside its heuristics (the same numbers as evaluating them directly),
    in its tables and figures; a missing file or one of another lambda is refused by name."""
    from sb3_uav.evaluation import evaluate_on_heldout
    from sb3_uav.learners.model_files import load_model
    from sb3_uav.training.trainer import train

    base = load_preset(write_preset(tmp_path, learners=[], heuristics=["greedy"]))
    for weight in base.aoi_weights:
        run = TrainingRun(
            algo="ddpg",
            config=base.config(weight),
            env_steps=20,
            n_envs=1,
            hyperparams={
                "learning_starts": 10,
                "batch_size": 8,
                "policy_kwargs": {"net_arch": [8]},
            },
            out=tmp_path / "trained" / f"ddpg_lam{weight:g}_seed0",
            checkpoint_freq=None,
            eval_freq=0,
        )
        train(run, progress_bar=False)
    template = str(tmp_path / "trained" / "ddpg_lam{aoi_weight}_seed{seed}.zip")
    preset_file = write_preset(
        tmp_path, learners=[], heuristics=["greedy"], models={"mine": template}
    )
    out = tmp_path / "results"
    assert cli.main(["benchmark", "--preset", preset_file, "--out", str(out), "--no-progress"]) == 0
    assert "4 runs done" in capsys.readouterr().out
    rows = {(r["method"], float(r["aoi_weight"])): r for r in read_rows(out / "results.csv")}
    assert set(rows) == {("mine", 0.0), ("mine", 0.5), ("greedy", 0.0), ("greedy", 0.5)}
    assert rows["mine", 0.5]["kind"] == "model" and int(rows["mine", 0.5]["timesteps"]) == 0
    model, _, _ = load_model(tmp_path / "trained" / "ddpg_lam0.5_seed0.zip")
    direct = evaluate_on_heldout(model, base.config(0.5), n_episodes=base.eval_episodes, seed=0)
    assert float(rows["mine", 0.5]["episode_return"]) == pytest.approx(direct.episode_return.mean())
    assert load_results(out).methods == ["mine", "greedy"]
    # A lambda without its file, and a file of another lambda, are named.
    missing = write_preset(
        tmp_path, learners=[], heuristics=[], aoi_weights=[0.25], models={"mine": template}
    )
    with pytest.raises(BenchmarkError, match=r"no model file .*ddpg_lam0\.25_seed0\.zip"):
        runner.run_job(
            load_preset(missing), benchmark.Job("mine", "model", 0.25, 0), tmp_path / "r2"
        )
    same = {"mine": str(tmp_path / "trained" / "ddpg_lam0_seed{seed}.zip")}
    other = load_preset(write_preset(tmp_path, learners=[], heuristics=[], models=same))
    with pytest.raises(BenchmarkError, match=r"aoi_weight 0\.0, not 0\.5"):
        runner.run_job(other, benchmark.Job("mine", "model", 0.5, 0), tmp_path / "r3")
    # A chosen model whose run has not written its final model yet is not final either.
    trained = tmp_path / "trained"
    shutil.copy(trained / "ddpg_lam0.5_seed0.zip", trained / "early_best.zip")
    shutil.copy(trained / "ddpg_lam0.5_seed0.yaml", trained / "early.yaml")
    early = {"mine": str(trained / "early_best.zip")}
    early_preset = load_preset(
        write_preset(tmp_path, learners=[], heuristics=[], aoi_weights=[0.5], models=early)
    )
    with pytest.raises(BenchmarkError, match=r"has not finished \(early\.zip is missing\)"):
        runner.run_job(early_preset, benchmark.Job("mine", "model", 0.5, 0), tmp_path / "r4")
    # Another file under the same name: the earlier result is not reused.
    shutil.copy(trained / "ddpg_lam0_seed0.zip", trained / "ddpg_lam0.5_seed0.zip")
    job = benchmark.Job("mine", "model", 0.5, 0)
    with pytest.raises(BenchmarkError, match=r"other settings .*differing: model"):
        runner.read_finished_run(load_preset(preset_file), job, out)


def test_a_model_job_is_resolved_by_the_resolver_in_the_check_and_in_its_run(
    tmp_path, monkeypatch, capsys
):
    """Issue 32.4: the check before the first run and the run load a ``models`` file the same
    way, through ``sb3_uav.analysis.methods.resolve_model``, each reading NAME.yaml once."""
    from sb3_uav.analysis import methods
    from sb3_uav.files import read_yaml_mapping
    from sb3_uav.learners.factory import make_model

    preset_file = write_preset(
        tmp_path,
        learners=[],
        heuristics=[],
        aoi_weights=[0.5],
        models={"mine": str(tmp_path / "m_lam{aoi_weight}_seed{seed}.zip")},
    )
    config = load_preset(preset_file).config(0.5)
    run = TrainingRun(algo="ddpg", config=config, out=tmp_path / "m_lam0.5_seed0")
    make_model("ddpg", config=config, buffer_size=100).save(run.model_path)
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    resolved, reads = [], []
    resolve_model, read = methods.resolve_model, read_yaml_mapping

    def counted_resolve(path, *args, **kwargs):
        resolved.append(Path(path).name)
        return resolve_model(path, *args, **kwargs)

    def counted_read(path, *args, **kwargs):
        reads.append(Path(path).name)
        return read(path, *args, **kwargs)

    monkeypatch.setattr(methods, "resolve_model", counted_resolve)
    for name in ("sb3_uav.files", "sb3_uav.learners.model_files"):
        monkeypatch.setattr(f"{name}.read_yaml_mapping", counted_read)
    out = str(tmp_path / "out")
    assert cli.main(["benchmark", "--preset", preset_file, "--out", out, "--no-progress"]) == 0
    # Before: the check loaded it through load_model, not the resolver (one resolve, the run's).
    assert resolved == ["m_lam0.5_seed0.zip"] * 2
    assert [name for name in reads if name.startswith("m_")] == ["m_lam0.5_seed0.yaml"] * 2


@pytest.mark.parametrize(
    ("models", "message"),
    [
        ({"greedy": "a_{seed}.zip"}, "must be a new method name"),
        ({"mine": "a_{lam}.zip"}, "may use only the placeholders"),
        ({"mine": "a.pt"}, r"must be the path of a \.zip model file"),
        (["a.zip"], "models must map method names"),
    ],
)
def test_bad_trained_models_are_refused_naming_the_entry(tmp_path, models, message):
    with pytest.raises(BenchmarkError, match=message):
        load_preset(write_preset(tmp_path, models=models))


def test_a_learner_run_chooses_on_validation_layouts_and_is_scored_on_the_test_ones(tmp_path):
    """Issue 30.2: the learning curve's evaluations, which choose NAME_best.zip, use the
    validation seed; the result that the tables report stays on the preset's test seed 0."""
    from sb3_uav.cli_args import VALIDATION_EVAL_SEED

    preset = load_preset(write_preset(tmp_path, learners=["ddpg"], aoi_weights=[0.5]))
    job = benchmark.Job("ddpg", "learner", 0.5, 0)
    record = runner.run_job(preset, job, tmp_path)
    assert preset.eval_seed == 0 and record["settings"]["eval_seed"] == 0
    assert record["settings"]["curve_eval_seed"] == VALIDATION_EVAL_SEED
    models = tmp_path / "runs" / "models"
    recorded = yaml.safe_load((models / f"{job.name}.yaml").read_text())
    assert recorded["eval_seed"] == VALIDATION_EVAL_SEED
    chosen = json.loads((models / f"{job.name}_best.json").read_text())
    assert chosen["eval_seed"] == VALIDATION_EVAL_SEED
