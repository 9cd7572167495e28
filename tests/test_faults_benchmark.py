"""Bad benchmark inputs, each refused in one line before any run starts (issue 30.11, 30.13,
30.20): a preset whose runs could not run (hyperparameters, model files), broken and fuzzed
preset files, a second benchmark on one ``--out``, and stored tables that ``--replot`` must
not draw."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import TINY_PRESET, usage_error
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sb3_uav.benchmark import BenchmarkError, load_preset, runner
from sb3_uav.cli import commands as cli

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "docs" / "benchmark-data"
FUZZ = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
}


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if any run starts (the runner's ``run_job``)."""

    def started(preset, job, out, device="cpu"):
        raise AssertionError(f"run {job.name} started")

    monkeypatch.setattr(runner, "run_job", started)


def _preset_file(tmp_path: Path, text: str | None = None, **changes) -> str:
    path = tmp_path / "preset.yaml"
    path.write_text(text if text is not None else yaml.safe_dump({**TINY_PRESET, **changes}))
    return str(path)


def _refused(capsys, tmp_path: Path, preset: str, *flags: str) -> str:
    """The one usage line of a benchmark of ``preset``, which must leave no ``--out``."""
    out = tmp_path / "out"
    line = usage_error(capsys, ["benchmark", "--preset", preset, "--out", str(out), *flags])
    assert not out.exists()
    return line


# Point 1: every run of the preset checked before the first starts ---------------------------

SHIPPED_DDPG = str(SHIPPED / "models" / "ddpg_lam{aoi_weight}_seed{seed}.zip")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        # Before: each a FAILED line at the end, after the other runs had spent their CPU.
        (
            {"learners": ["ddpg", "cadtc"], "hyperparams": {"cadtc": {"imitation": {
                "teacher": "auction-local", "bc_alpha": 2.5}}}},
            "learner cadtc: hyperparameters of cadtc: hyperparameter imitation.bc_alpha with "
            "bc_reference 'teacher' needs a teacher that reads the student's own observations",
        ),
        (
            {"hyperparams": {"ddpg": {"imitation": {"teacher": "bogus"}}}},
            "learner ddpg: hyperparameters of ddpg: hyperparameter imitation.teacher must be one",
        ),
        (
            {"learners": ["ddpg", "cadtc"],
             "hyperparams": {"cadtc": {"policy_kwargs": {"critic_observation": "bogus"}}}},
            "'policy_kwargs.critic_observation' must be one of ['local', 'joint', 'state']",
        ),
        (
            {"learners": ["ddpg", "ippo"], "hyperparams": {"ippo": {"clip_range": "abc"}}},
            "learner ippo: hyperparameters of ippo: hyperparameter 'clip_range' must be a finite",
        ),
        (
            {"learners": ["ippo"], "hyperparams": {"ippo": {"action_noise": {"sigma": 0.1}}}},
            "learner ippo: hyperparameters of ippo: unknown hyperparameter 'action_noise'",
        ),
        (
            {"models": {"mine": "/nowhere/m_lam{aoi_weight}_seed{seed}.zip"}},
            "models.mine at lambda 0, seed 0: no model file /nowhere/m_lam0_seed0.zip",
        ),
        # A shipped model of the paper's scenario in the tiny preset's.
        (
            {"aoi_weights": [0.5], "models": {"shipped": SHIPPED_DDPG}},
            "models.shipped at lambda 0.5, seed 0: "
            f"{SHIPPED_DDPG.format(aoi_weight='0.5', seed=0)} was trained with other scenario "
            "values than the job's (episode_length 25, not 10",
        ),
        # A replay buffer beyond any memory: refused by the hyperparameter check's cap.
        (
            {"hyperparams": {"common": {"buffer_size": 10**15}}},
            "learner ddpg: hyperparameters of ddpg: hyperparameter 'buffer_size' must be an "
            "integer in [1, 100,000,000]",
        ),
    ],
)  # fmt: skip
def test_a_run_that_could_not_run_is_refused_before_any_starts(
    tmp_path, capsys, no_run, changes, message
):
    line = _refused(capsys, tmp_path, _preset_file(tmp_path, **changes))
    assert line.startswith("sb3-uav benchmark: error: --preset: ") and message in line, line


def test_the_preset_check_passes_the_shipped_presets_and_says_what_the_budget_draws(tmp_path):
    from sb3_uav.benchmark.checks import check_runs

    for name in ("quick", "paper"):
        assert check_runs(load_preset(name)) == []
    (note,) = check_runs(load_preset(_preset_file(tmp_path, curve_every_env_steps=50)))
    # Before: no line for one point (only for none).
    assert note == (
        "1 learning-curve point per learner run (one every 50 env steps in a budget of 60): "
        "Fig. 3 needs two for a curve; --curve-every 30 gives two"
    )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"models": {"mine": "/nowhere/m_lam{aoi_weight}_seed{seed}.zip"}},
            "models.mine at lambda 0, seed 0: no model file /nowhere/m_lam0_seed0.zip",
        ),
        (
            {"hyperparams": {"common": {"buffer_size": 10**15}}},
            "learner ddpg: hyperparameters of ddpg: hyperparameter 'buffer_size' must be an",
        ),
    ],
)
def test_run_benchmark_from_python_checks_every_run_before_any_starts(
    tmp_path, no_run, changes, message
):
    """Issue 32.4: the check before the first run is the runner's, not only the CLI's."""
    preset = load_preset(_preset_file(tmp_path, **changes))
    out = tmp_path / "out"
    # Before: each run started (here: the no_run fixture's AssertionError, a FAILED run) and
    # the outputs were written.
    with pytest.raises(BenchmarkError, match=re.escape(message)):
        runner.run_benchmark(preset, out, progress_bar=False)
    assert not out.exists()


def test_a_benchmark_checks_its_runs_once(tmp_path, capsys, monkeypatch):
    from sb3_uav.benchmark import checks, command

    calls: list[str] = []
    original = checks.check_runs

    def counted(preset, out=None):
        calls.append(str(out))
        return original(preset, out)

    for module in (checks, command, runner):
        monkeypatch.setattr(module, "check_runs", counted)
    preset = _preset_file(tmp_path, learners=[], heuristics=["greedy"], aoi_weights=[0.5])
    out = tmp_path / "cli"
    assert cli.main(["benchmark", "--preset", preset, "--out", str(out), "--no-progress"]) == 0
    # The CLI checks before it locks --out, and its run_benchmark does not check again.
    assert calls == [str(out)]
    calls.clear()
    runner.run_benchmark(load_preset(preset), tmp_path / "python", progress_bar=False)
    # Before: run_benchmark called from Python checked nothing.
    assert calls == [str(tmp_path / "python")]


# Point 6: broken preset files, one line each before any run ----------------------------------


# (Broken preset keys themselves, e.g. ``learners: 5`` or ``7: x``, were refused before these
# checks: tests/test_faults.py, test_preset_fields_of_the_wrong_type_are_one_usage_line.)
@pytest.mark.parametrize(
    ("text", "message"),
    [
        # Before: each became a FAILED line per run, after the others had spent their CPU.
        # Unknown keys.
        ("hyperparams: {common: {batch_sise: 16}}", "unknown hyperparameter 'batch_sise'"),
        ("hyperparams: {ddpg: {imitation: {teachr: auction}}}", "unknown key(s) ['teachr']"),
        # Wrong types.
        ("hyperparams: {ddpg: {gamma: x}}", "hyperparameter 'gamma' must be a finite number"),
        ("hyperparams: {common: {action_noise: 0.3}}", "'action_noise' must be a mapping"),
        # Empty lists.
        ("hyperparams: {common: {train_freq: []}}", "'train_freq' must be an integer >= 1 or"),
        ("hyperparams: {common: {learning_rate: []}}", "'learning_rate' must be a finite"),
        # Learners that cannot take their section.
        ("hyperparams: {maddpg: {imitation: {}}}", "imitation warm-starts the per-agent"),
        (
            "learners: [cadtc]\nhyperparams: {cadtc: {policy_kwargs: {features_extractor_kwargs: "
            "{num_neighbours: 7}}}}",
            "learner cadtc: its model cannot be built: ValueError: policy_kwargs."
            "features_extractor_kwargs.num_neighbours = 7 but the scenario observes 2",
        ),
        # Non-string keys.
        ("hyperparams: {common: {1: 2}}", "unknown hyperparameter 1 (not an argument of DDPG)"),
        ("hyperparams: {common: {policy_kwargs: {2: 3}}}", "'policy_kwargs.2'"),
        # Huge values: before, accepted, then run for ever or fill the memory.
        ("env_steps: 1000000000000000000000", "env_steps must be at most 1,000,000,000"),
        ("n_envs: 1000000000", "n_envs must be at most 1,024"),
        ("eval_episodes: 1000000000000", "eval_episodes must be at most 100,000"),
        ("curve_episodes: 1000000000000", "curve_episodes must be at most 100,000"),
        (
            "hyperparams: {common: {policy_kwargs: {net_arch: [1000000000000]}}}",
            "hyperparameter 'policy_kwargs.net_arch' must be a list of layer sizes (integers in "
            "[1, 16,384])",
        ),
    ],
)
def test_a_broken_preset_file_is_one_line_before_any_run(tmp_path, capsys, no_run, text, message):
    # The broken lines replace the tiny preset's keys of their names (a YAML key is unique).
    keys = {line.split(":")[0] for line in text.splitlines()}
    kept = yaml.safe_dump({key: value for key, value in TINY_PRESET.items() if key not in keys})
    line = _refused(capsys, tmp_path, _preset_file(tmp_path, text=f"{kept}{text}\n"))
    assert line.startswith("sb3-uav benchmark: error: --preset: ") and message in line, line


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--n-envs", "100000"], "--n-envs: preset 'preset': n_envs must be at most 1,024"),
        (["--episodes", "10000000000"], "--episodes: preset 'preset': env_steps must be at most"),
        (["--curve-every", "-5"], "argument --curve-every: must be an integer >= 0, got -5"),
        (["--learners", "ippo"], None),
    ],
)
def test_a_flag_that_breaks_the_preset_is_one_line_naming_it(
    tmp_path, capsys, no_run, flags, message
):
    hyperparams = {"ippo": {"clip_range": -1}}
    line = _refused(capsys, tmp_path, _preset_file(tmp_path, hyperparams=hyperparams), *flags)
    expected = message or "learner ippo: hyperparameters of ippo: hyperparameter 'clip_range'"
    assert expected in line, line


HYPERPARAMETER_KEYS = (
    "learning_rate", "batch_size", "buffer_size", "gamma", "tau", "train_freq",
    "gradient_steps", "learning_starts", "action_noise", "updates_per_episode", "policy_kwargs",
    "imitation", "policy_delay", "target_policy_noise", "no_such_key",
)  # fmt: skip
leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["step", "episode", "auction-joint", "normal", "state", "abc", ""]),
)
values = st.recursive(
    leaf,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.sampled_from(["sigma", "type", "net_arch", "teacher", "x"]), inner)
    ),
    max_leaves=5,
)


@settings(max_examples=25, **FUZZ)
@given(
    section=st.sampled_from(["common", "ddpg", "maddpg"]),
    hyperparams=st.dictionaries(st.sampled_from(HYPERPARAMETER_KEYS), values, max_size=3),
)
def test_fuzzed_hyperparameters_pass_the_check_or_are_one_benchmark_error(
    tmp_path_factory, section, hyperparams
):
    from sb3_uav.benchmark.checks import check_runs

    folder = tmp_path_factory.mktemp("preset")
    path = _preset_file(folder, hyperparams={section: hyperparams})
    try:
        preset = load_preset(path)
        check_runs(preset)
    except BenchmarkError as error:
        assert "\n" not in str(error).strip()
        event(str(error)[:50])


# Point 2: one benchmark per --out ---------------------------------------------------------------

HOLD = (
    "import sys, time\n"
    "from sb3_uav.files import OutputLock\n"
    "with OutputLock(sys.argv[1]):\n"
    "    print('locked', flush=True)\n"
    "    time.sleep(120)\n"
)


def test_a_second_benchmark_on_one_out_is_refused_naming_the_first(tmp_path, capsys, no_run):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out / "benchmark")], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "locked\n"
        preset = _preset_file(tmp_path, learners=[])
        argv = ["benchmark", "--preset", preset, "--out", str(out), "--no-progress"]
        # Before: no lock, the second benchmark ran beside the first.
        line = usage_error(capsys, argv)
        assert line == (
            f"sb3-uav benchmark: error: --out: {out / 'benchmark'} is being written by process "
            f"{holder.pid} (lock {out / 'benchmark.lock'}): wait for it to finish, or write to "
            "another --out"
        )
        assert not (out / "runs").exists()
        line = usage_error(capsys, ["benchmark", "--replot", "--out", str(out)])
        assert f"by process {holder.pid}" in line
    finally:
        holder.kill()
        holder.wait()


def test_the_lock_of_a_benchmark_that_died_is_taken_over(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / "benchmark.lock").write_text(f"{dead.pid}\n")
    owners = []
    original = runner.run_job

    def run_job(preset, job, out_, device="cpu"):
        owners.append((out / "benchmark.lock").read_text().strip())
        return original(preset, job, out_, device)

    monkeypatch.setattr(runner, "run_job", run_job)
    preset = _preset_file(tmp_path, learners=[], heuristics=["greedy"], aoi_weights=[0.5])
    argv = ["benchmark", "--preset", preset, "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    # Held by this benchmark while it ran (before: the dead PID stayed), released at its end.
    assert owners == [str(os.getpid())]
    assert not (out / "benchmark.lock").exists()
    # Released too when the runner refuses the next call, after the lock was taken.
    other = _preset_file(tmp_path, learners=[], heuristics=["greedy"], aoi_weights=[0.5],
                         eval_episodes=3)  # fmt: skip
    line = usage_error(capsys, ["benchmark", "--preset", other, "--out", str(out)])
    assert "was made with other settings" in line
    assert not (out / "benchmark.lock").exists()


# Point 3: --replot validates every row it reads back ------------------------------------------


def _stored(folder: Path) -> Path:
    """A benchmark folder of the shipped record and the first rows of its tables."""
    folder.mkdir()
    for name in ("preset.yaml", "summary.json"):
        shutil.copy(SHIPPED / name, folder / name)
    for name in ("results.csv", "episodes.csv", "curves.csv"):
        lines = (SHIPPED / name).read_text(encoding="utf-8").splitlines(keepends=True)
        (folder / name).write_text("".join(lines[:4]), encoding="utf-8")
    return folder


def _set_cell(path: Path, line: int, column: str, value: str) -> None:
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = lines[line - 1].rstrip("\n").split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells) + "\n"
    path.write_text("".join(lines), encoding="utf-8")


@pytest.mark.parametrize(
    ("name", "line", "column", "value", "allowed"),
    [
        # Before: each drawn into the figures and table.md without a word.
        ("results.csv", 2, "mean_aoi", "nan", "a finite number"),
        ("results.csv", 3, "episode_return", "inf", "a finite number"),
        ("episodes.csv", 2, "mean_energy", "-inf", "a finite number"),
        ("results.csv", 2, "kind", "'teacher'", "one of learner, model, heuristic"),
        ("results.csv", 2, "seed", "-7", "a training seed, an integer in [0, 1000000)"),
        ("episodes.csv", 3, "seed", "-7", "a training seed, an integer in [0, 1000000)"),
        ("results.csv", 2, "aoi_weight", "1.7", "a lambda in [0, 1]"),
        ("curves.csv", 2, "aoi_weight", "1.7", "a lambda in [0, 1]"),
        ("curves.csv", 2, "mean_aoi_ci95", "-1", "a finite number >= 0 or nan"),
        ("episodes.csv", 2, "episode", "1.5", "an integer >= 0"),
        ("results.csv", 2, "wall_seconds", "nan", "a finite number >= 0"),
    ],
)
def test_replot_refuses_a_stored_row_naming_file_row_and_field(
    tmp_path, capsys, name, line, column, value, allowed
):
    folder = _stored(tmp_path / "bench")
    _set_cell(folder / name, line, column, value.strip("'"))
    error = usage_error(capsys, ["benchmark", "--replot", "--out", str(folder)])
    assert error == (
        f"sb3-uav benchmark: error: --replot: {folder / name} line {line}: {column} must be "
        f"{allowed}, got {value}"
    )
    assert not (folder / "fig4_pareto.png").exists()
