"""The benchmark engine and its figures: Pareto and hypervolume arithmetic, presets, an
end-to-end run of a tiny preset, resume without retraining, and replotting from the CSVs."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import yaml

from envs import UAVAoIConfig
from sb3_uav import benchmark, cli, plots
from sb3_uav.benchmark import BenchmarkError, BenchmarkPreset, load_preset
from sb3_uav.training import TrainingRun

FIGURES = ("fig3_learning_curves.png", "fig4_pareto.png", "hypervolume.png")
OUTPUTS = ("results.csv", "curves.csv", "episodes.csv", "table.md", "preset.yaml", *FIGURES)

TINY = {
    "base": "quick",
    "description": "tiny test preset",
    "learners": ["ddpg", "maddpg"],
    "heuristics": ["greedy", "random"],
    "aoi_weights": [0, 0.5],
    "seeds": [0],
    "env_steps": 60,
    "learning_starts_env_steps": 20,
    "eval_episodes": 4,
    "curve_every_env_steps": 30,
    "curve_episodes": 2,
    "tensorboard": False,
    "scenario": {"num_uavs": 2, "num_sensors": 3, "episode_length": 10},
    "hyperparams": {
        "common": {
            "batch_size": 16,
            "buffer_size": 1000,
            "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [16]},
        }
    },
}


def write_preset(tmp_path, **changes) -> str:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY, **changes}))
    return str(path)


def read_rows(path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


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
    assert plots.non_dominated(points).tolist() == [True, True, True, False, True, False]
    assert plots.non_dominated(np.array([[5.0, 5.0]])).tolist() == [True]


def test_hypervolume_of_a_staircase():
    # Reference (4, 4); rectangles from x = 1, 2, 3 to the next x: 1*1 + 1*2 + 1*3 = 6.
    front = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]]
    assert plots.hypervolume_2d(np.array(front), (4.0, 4.0)) == pytest.approx(6.0)
    # Order, dominated points and duplicates change nothing.
    messy = [[3.0, 1.0], [3.0, 3.0], [1.0, 3.0], [2.0, 2.0], [2.0, 2.0], [3.5, 3.5]]
    assert plots.hypervolume_2d(np.array(messy), (4.0, 4.0)) == pytest.approx(6.0)
    # A single point: the rectangle to the reference.
    assert plots.hypervolume_2d(np.array([[1.0, 2.0]]), (4.0, 5.0)) == pytest.approx(9.0)
    # Points not strictly inside the reference add nothing.
    assert plots.hypervolume_2d(np.array([[4.0, 1.0], [5.0, 0.0]]), (4.0, 4.0)) == 0.0
    assert plots.hypervolume_2d(np.zeros((0, 2)), (4.0, 4.0)) == 0.0


def test_normalised_hypervolume_bounds():
    config = UAVAoIConfig()
    ideal, worst = plots.objective_bounds(config)
    # T = 25: the AoI after slot t without any upload is 1 + t, mean 1 + 26 / 2 = 14 slots.
    assert worst.tolist() == [14.0, 1.0]
    assert ideal == pytest.approx([1.0, 1.0 / (1.0 + 3.0 * 0.2**2)])
    reference = plots.hypervolume_reference(config)
    assert reference == pytest.approx(worst + 0.1 * (worst - ideal))
    # The ideal point dominates the whole box; the worst corner only the 10% margin: 0.01/1.21.
    assert plots.normalised_hypervolume(ideal[None], config) == pytest.approx(1.0)
    assert plots.normalised_hypervolume(worst[None], config) == pytest.approx(0.01 / 1.21)
    # Half-way in both objectives: (1.1 - 0.5)^2 / 1.21.
    middle = (ideal + worst) / 2
    assert plots.normalised_hypervolume(middle[None], config) == pytest.approx(0.36 / 1.21)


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
    (row,) = plots.aggregate(rows)
    assert row["n_seeds"] == 2
    # Per layout: (2 + 4) / 2 = 3 and (4 + 6) / 2 = 5 -> mean 4, s = sqrt(2), t_{0.975, 1} = 12.706.
    assert row["mean_aoi"] == pytest.approx(4.0)
    assert row["mean_aoi_ci95"] == pytest.approx(12.7062 * math.sqrt(2.0) / math.sqrt(2.0), 1e-4)
    # Seed means 3 and 5: the same numbers over seeds.
    assert row["mean_aoi_seed_ci95"] == pytest.approx(12.7062, 1e-4)
    assert row["mean_energy_ci95"] == 0.0


def test_hypervolumes_per_method_and_front():
    config = UAVAoIConfig(episode_length=9)  # worst AoI 1 + 10 / 2 = 6
    ideal, worst = plots.objective_bounds(config)
    assert worst.tolist() == [6.0, 1.0]
    aggregated = [
        {"method": "a", "aoi_weight": 0.0, "mean_aoi": 1.0, "mean_energy": ideal[1]},
        {"method": "a", "aoi_weight": 1.0, "mean_aoi": 6.0, "mean_energy": 1.0},
    ]
    (volume,) = plots.hypervolumes(aggregated, config)
    assert volume["hypervolume"] == pytest.approx(1.0)
    assert volume["front_aoi_weights"] == [0.0]
    assert volume["seed_hypervolumes"] == []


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


def test_cli_usage_errors(tmp_path, capsys):
    for argv, message in (
        (["--preset", "nope"], "unknown preset 'nope'"),
        (["--replot", "--out", str(tmp_path)], "not a benchmark output folder"),
        (["--jobs", "0"], "must be an integer >= 1"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["benchmark", *argv])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err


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
    original = benchmark.run_job

    def counting_run_job(*args, **kwargs):
        calls.append(args[1].name)
        return original(*args, **kwargs)

    monkeypatch.setattr(benchmark, "run_job", counting_run_job)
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


def test_a_failing_run_does_not_stop_the_others(tmp_path, monkeypatch, capsys):
    preset_file = write_preset(tmp_path, learners=[], aoi_weights=[0.5])
    original = benchmark.run_job

    def failing_for_random(preset, job, out, device="cpu"):
        if job.method == "random":
            raise RuntimeError("boom")
        return original(preset, job, out, device)

    monkeypatch.setattr(benchmark, "run_job", failing_for_random)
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
    benchmark._keep_curve_up_to_checkpoint(curve_file, run)
    assert not curve_file.exists()

    # A checkpoint at 40 timesteps: the points up to it stay, later ones are redone.
    run.checkpoint_dir.mkdir(parents=True)
    (run.checkpoint_dir / f"{run.name}_40_steps.zip").write_bytes(b"")
    curve_file.write_text(points)
    benchmark._keep_curve_up_to_checkpoint(curve_file, run)
    assert [p["timesteps"] for p in benchmark._read_curve(curve_file)] == [20, 40]
