"""``sb3-uav tune``'s bad inputs (issue 30): a search space that does not fit the learner,
broken space files, outputs in unwritable places and flags that clash. Each is one line
(``sb3-uav tune: error: ...``) and exit 2 before the storage, the study or any trial exists,
in the style of tests/test_faults.py."""

from __future__ import annotations

import functools
import textwrap
from pathlib import Path

import pytest
from conftest import usage_error
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

FUZZ = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
}


@pytest.fixture(autouse=True)
def tune_registered():
    pytest.importorskip("optuna")
    import sb3_uav.tuning.cli  # noqa: F401  (registers tune)


def refused(capsys, tmp_path: Path, *flags: str) -> str:
    """The one-line usage error of ``sb3-uav tune`` with ``flags``, after checking that
    nothing was created: no storage file, no run folder."""
    storage = f"sqlite:///{tmp_path / 's.db'}"
    argv = ["tune", "--storage", storage, "--log-dir", str(tmp_path / "runs"), "--no-plots"]
    line = usage_error(capsys, [*argv, "--n-trials", "1", "--env-steps", "50", *flags])
    assert line.startswith("sb3-uav tune: error: ")
    assert not (tmp_path / "s.db").exists()
    assert not (tmp_path / "runs").exists()
    return line


def space_file(tmp_path: Path, text: str) -> str:
    path = tmp_path / "space.yaml"
    path.write_text(textwrap.dedent(text))
    return str(path)


# 1, 5. The whole space checked against the learner, both ends of every range ---------------

MISFITS = [
    # Before (each): the study created, then every trial failed with a traceback of
    # validate_hyperparams (or trained until the bad end was drawn).
    ("mappo", "ddpg", "unknown hyperparameter 'tau' (not an argument of PPO)"),
    (
        "ippo",
        "gru:\n  categorical: [32, 64]\n"
        "  to: policy_kwargs.features_extractor_kwargs.gru_hidden_size\n",
        "unknown hyperparameter 'policy_kwargs.features_extractor_kwargs.gru_hidden_size'",
    ),
    ("ddpg", "t:\n  float: {low: 0.001, high: 0.05}\n  to: tua\n", "did you mean 'tau'?"),
    ("ddpg", "s:\n  int: {low: 0, high: 3}\n  to: seed\n", "'seed' is given by sb3-uav itself"),
    (
        "ddpg",
        "g:\n  float: {low: 0.01, high: 1.5}\n  to: gamma\n  transform: one_minus\n",
        "a trial with g = 1.5 would fail: hyperparameters of ddpg: hyperparameter 'gamma' must "
        "be a finite number in [0.0, 1.0], got -0.5",
    ),
    ("ddpg", "w:\n  float: {low: 0.0, high: 2.0}\n  to: scenario.aoi_weight\n", "aoi_weight must"),
    ("ddpg", "w:\n  float: {low: 0.0, high: 1.0}\n  to: scenario.bogus\n", "field(s) ['bogus']"),
    # A choice's value (what `values` turns it into) is checked too.
    (
        "ddpg",
        "a:\n  categorical: [ok, thin]\n  to: policy_kwargs.net_arch\n  values:\n"
        "    ok: [64, 64]\n    thin: [64, 0]\n",
        "a trial with a = 'thin' would fail",
    ),
    # 5. An int range whose low end is 0 for a parameter that must be positive.
    (
        "ddpg",
        "b:\n  int: {low: 0, high: 256}\n  to: batch_size\n",
        "'batch_size' must be an integer",
    ),
    (
        "ippo",
        "n:\n  int: {low: 0, high: 50}\n  to: n_steps\n",
        "'n_steps' must be an integer in [1, 1,048,576], got 0",
    ),
    (
        "ippo",
        "e:\n  int: {low: 0, high: 9}\n  to: n_epochs\n",
        "'n_epochs' must be an integer >= 1",
    ),
    # The features extractor's widths (before: checked by name only, the 0 end passed).
    (
        "cadtc",
        "g:\n  int: {low: 0, high: 64}\n"
        "  to: policy_kwargs.features_extractor_kwargs.gru_hidden_size\n",
        "would fail: hyperparameters of cadtc: hyperparameter "
        "'policy_kwargs.features_extractor_kwargs.gru_hidden_size' must be an integer in "
        "[1, 16,384], got 0",
    ),
    (
        "cadtc-nosc",
        "m:\n  categorical: [wide, none]\n"
        "  to: policy_kwargs.features_extractor_kwargs.encoder_arch\n"
        "  values:\n    wide: [128, 64]\n    none: [128, 0]\n",
        "a trial with m = 'none' would fail",
    ),
    # A size far beyond memory at the high end (before: passed until it was drawn).
    (
        "ddpg",
        "b:\n  int: {low: 8, high: 30}\n  to: batch_size\n  transform: exp2\n",
        "[1, 1,048,576]",
    ),
]


@pytest.mark.parametrize(("algo", "space", "message"), MISFITS)
def test_a_space_that_does_not_fit_the_learner_is_refused_before_the_study(
    capsys, tmp_path, algo, space, message
):
    from sb3_uav.tuning.samplers import space_path

    path = str(space_path(space)) if "\n" not in space else space_file(tmp_path, space)
    line = refused(capsys, tmp_path, "--algo", algo, "--space", path)
    assert f"does not fit {algo}" in line
    assert message in line


def test_only_the_drawn_ends_of_a_stepped_range_are_checked(tmp_path):
    from sb3_uav.tuning.objective import TuningSetup
    from sb3_uav.tuning.study import check_space

    # Optuna draws 0.0, 0.5 and 1.0 (gamma 1, 0.5, 0): a check of 1.05 (gamma -0.05) would
    # refuse a space whose trials all run.
    text = "g:\n  float: {low: 0.0, high: 1.05, step: 0.5}\n  to: gamma\n  transform: one_minus\n"
    setup = TuningSetup(algo="ddpg", space_file=space_file(tmp_path, text))
    assert [p.ends() for p in setup.space.parameters] == [(0.0, 1.0)]
    check_space(setup)
    text = "e:\n  int: {low: 1, high: 10, step: 4}\n  to: n_epochs\n"
    setup = TuningSetup(algo="ippo", space_file=space_file(tmp_path, text))
    assert [p.ends() for p in setup.space.parameters] == [(1, 9)]


def test_the_study_api_refuses_such_a_space_and_creates_no_study(tmp_path):
    import optuna
    from sb3_uav.tuning.objective import TuningSetup
    from sb3_uav.tuning.samplers import space_path
    from sb3_uav.tuning.storage import make_storage
    from sb3_uav.tuning.study import open_study

    storage = make_storage(f"sqlite:///{tmp_path / 's.db'}")
    setup = TuningSetup(algo="mappo", space_file=str(space_path("ddpg")))
    with pytest.raises(ValueError, match="does not fit mappo"):
        open_study(setup, "misfit", storage)
    assert optuna.get_all_study_names(storage) == []


@pytest.mark.parametrize(
    ("fixed", "message"),
    [
        # Before (each): the study created, then every trial failed (a ValueError of
        # keep_teacher_in_objective, a TypeError at the first update).
        (
            "imitation: {teacher: auction, bc_alpha: 2.5}\n",
            "needs a teacher that reads the student's own observations, and 'auction' does not",
        ),
        ("gamma: null\n", "'gamma' is null, which DDPG does not take"),
    ],
)
def test_fixed_hyperparams_that_no_trial_can_train_are_refused(capsys, tmp_path, fixed, message):
    path = tmp_path / "fixed.yaml"
    path.write_text(fixed)
    line = refused(capsys, tmp_path, "--algo", "cadtc", "--hyperparams", str(path))
    assert line.startswith("sb3-uav tune: error: hyperparameters of cadtc: ") and message in line


# 6. Nothing left to search --------------------------------------------------------------


@pytest.mark.parametrize("algo", ["cadtc", "ippo"])
def test_tuned_hyperparams_that_fix_the_whole_space_are_refused(capsys, tmp_path, algo):
    # Before: a study of trials that all trained the same fixed hyperparameters.
    line = refused(capsys, tmp_path, "--algo", algo, "--hyperparams", "tuned")
    assert "nothing to search" in line
    assert "fix fewer of them, or give a --space with others" in line


def test_a_fixed_file_that_sets_every_parameter_of_a_space_is_refused(capsys, tmp_path):
    space = space_file(tmp_path, "t:\n  float: {low: 0.001, high: 0.05}\n  to: tau\n")
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text("tau: 0.01\n")
    line = refused(
        capsys, tmp_path, "--algo", "ddpg", "--space", space, "--hyperparams", str(fixed)
    )
    assert "nothing to search" in line


# 7. Broken space files: one line each, before the study ---------------------------------

BROKEN_SPACES = [
    ("p: 3\n", "parameter 'p': must be a mapping, got 3"),
    ("p: {float: {low: a, high: 1.0}, to: tau}\n", "low must be a finite float, got 'a'"),
    ("p: {float: {low: 0.001, high: .inf}, to: tau}\n", "high must be a finite float"),
    ("p: {int: {low: 1.5, high: 3}, to: n_epochs}\n", "low must be a finite int, got 1.5"),
    ("p: {float: {low: 0.001, high: 0.05}, to: 5}\n", "'to' must be a dotted path"),
    ("p: {float: {low: 0.001, high: 0.05}, to: a..b}\n", "'to' must be a dotted path"),
    ("p: {float: {low: 0.001, high: 0.05}, to: tau, range: 1}\n", "unknown keys ['range']"),
    ("p: {float: {low: 0.001, high: 0.05, steps: 1}, to: tau}\n", "float needs {low, high}"),
    ("p: {float: {low: 0.001}, to: tau}\n", "float needs {low, high}"),
    ("p: {float: {low: 0.05, high: 0.001}, to: tau}\n", "low 0.05 > high 0.001"),
    ("p: {float: {low: 0.0, high: 0.05, log: true}, to: tau}\n", "a log range needs low > 0"),
    ("p: {float: {low: -1.0, high: 0.05, log: true}, to: tau}\n", "a log range needs low > 0"),
    ("p: {float: {low: 0.001, high: 0.05, log: maybe}, to: tau}\n", "log must be true or false"),
    ("p: {int: {low: 1, high: 9, log: true, step: 2}, to: n_epochs}\n", "cannot be combined"),
    ("p: {float: {low: 0.001, high: 0.05}, int: {low: 1, high: 2}, to: tau}\n", "exactly one"),
    ("p: {to: tau}\n", "needs exactly one of ['float', 'int', 'categorical']"),
    ("p: {categorical: [], to: tau}\n", "categorical must be a non-empty list of choices"),
    ("p: {categorical: 0.01, to: tau}\n", "categorical must be a non-empty list of choices"),
    ("p: {categorical: [{a: 1}], to: tau}\n", "name structured values"),
    ("p: {categorical: [a, b], to: tau, values: {a: 0.01}}\n", "must map exactly the choices"),
    ("p: {float: {low: 0.001, high: 0.05}, to: tau, values: {a: 1}}\n", "for categorical"),
    ("p: {float: {low: 0.01, high: 0.2}, to: gamma, transform: cube}\n", "transform must be"),
    ("p: {float: {low: 0.001, high: 0.05}, to: tau}\nq: {categorical: [0.01], to: tau}\n", "two"),
    ("", "must be a non-empty mapping of parameters"),
    ("[tau]\n", "must hold a mapping, got list"),
    ("p: [\n", "is not valid YAML"),
    # The YAML reader refuses a key given twice (PyYAML keeps the last in silence).
    (
        "p: {float: {low: 0.001, high: 0.05}, to: tau}\np: {int: {low: 1, high: 2}, to: tau}\n",
        "the key 'p' is given twice",
    ),
    # Before, the rest: read as another parameter, a TypeError or a failure in every trial.
    ("1: {float: {low: 0.001, high: 0.05}, to: tau}\n", "parameter name 1 (int) is not text"),
    ("on: {float: {low: 0.001, high: 0.05}, to: tau}\n", "parameter name True (bool) is not text"),
    ("p: {float: {low: 0.001, high: 0.05}, to: tau, 1: 2, x: 3}\n", "unknown keys ['1', 'x']"),
    ("p: {float: {low: 0.01, high: 0.2}, to: gamma, transform: [exp2]}\n", "transform must be"),
    ("p: {int: {low: 1, high: 4, step: 0.5}, to: n_epochs}\n", "step must be a finite int > 0"),
    ("p: {float: {low: 0.001, high: 0.05, step: .nan}, to: tau}\n", "step must be a finite"),
    ("p: {float: {low: 0.001, high: 0.05, step: .inf}, to: tau}\n", "step must be a finite"),
]


@pytest.mark.parametrize(("text", "message"), BROKEN_SPACES)
def test_a_broken_space_file_is_one_line_before_the_study(capsys, tmp_path, text, message):
    line = refused(capsys, tmp_path, "--algo", "ddpg", "--space", space_file(tmp_path, text))
    assert message in line


scalars = st.one_of(
    st.integers(-3, 300),
    st.floats(allow_nan=True, allow_infinity=True),
    st.none(),
    st.booleans(),
    st.sampled_from(["", "a", "small"]),
)
targets = st.sampled_from(
    [
        *("tau", "gamma", "batch_size", "learning_rate", "policy_kwargs.net_arch", "seed", "tua"),
        *("action_noise.sigma", "scenario.aoi_weight", "scenario.num_uavs", "n_epochs"),
    ]
)
FAULTS = ("kind", "to", "low", "step", "transform", "junk")


@st.composite
def entries(draw: st.DrawFn) -> dict:
    """A parameter entry that parses (a range or choices, a target, maybe a transform or a
    choice's values) or, at times, one with a drawn fault in one of its parts."""
    kind = draw(st.sampled_from(["float", "int", "categorical"]))
    fault = draw(st.sampled_from(FAULTS)) if draw(st.integers(0, 3)) == 0 else None
    if kind == "categorical":
        choices = draw(st.lists(scalars, min_size=1, max_size=3, unique=True))
        entry: dict = {kind: choices}
        if draw(st.booleans()):
            layers = st.lists(st.integers(-1, 64), max_size=2)
            entry["values"] = {c: draw(st.one_of(scalars, layers)) for c in choices}
    else:
        low = draw(st.integers(-3, 300) if kind == "int" else st.floats(-10.0, 1000.0))
        body: dict = {"low": low, "high": low + draw(st.integers(0, 300))}
        if draw(st.booleans()):
            body["log"] = True
        elif draw(st.booleans()):
            body["step"] = draw(st.integers(1, 5))
        entry = {kind: body}
    entry["to"] = draw(targets)
    if draw(st.booleans()):
        entry["transform"] = draw(st.sampled_from(["exp2", "one_minus"]))
    if fault == "kind":
        entry[kind] = draw(scalars)
    elif fault in ("to", "transform", "junk"):
        entry[{"junk": draw(st.sampled_from(["x", 1, "int"]))}.get(fault, fault)] = draw(scalars)
    elif fault in ("low", "step") and kind != "categorical":
        entry[kind][fault] = draw(scalars)
    return entry


names = st.one_of(st.sampled_from(["p", "q", "r"]), st.sampled_from(["", 0, True]))
spaces = st.dictionaries(names, entries(), max_size=3)


@functools.cache
def ddpg_setup():
    from sb3_uav.tuning.objective import TuningSetup

    return TuningSetup(algo="ddpg")


@settings(max_examples=40, **FUZZ)
@given(data=spaces)
def test_fuzzed_spaces_are_refused_with_a_value_error_or_checked_through(data):
    """Any mapping the YAML reader could give: parsing and the check against the learner end
    in a ValueError (the CLI's one line), or the space is searchable, never another error."""
    from sb3_uav.tuning.samplers import parse_space
    from sb3_uav.tuning.study import check_space

    setup = ddpg_setup()
    try:
        setup.space = parse_space(data, name="fuzz.yaml")
        event("parsed")
        check_space(setup)
    except ValueError as error:
        assert "\n" not in str(error)
        return
    for parameter in setup.space.parameters:
        assert parameter.ends()


# 2. Outputs in unwritable places, refused at the start -----------------------------------


def test_an_export_or_log_dir_in_an_unwritable_place_is_refused_at_the_start(capsys, tmp_path):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("")
    # Before: every trial ran; the export failed at the end (FileNotFoundError, or a
    # traceback of NotADirectoryError), and --log-dir in the first trial.
    cases = [
        (["--export", "/proc/x/best.yaml"], "--export /proc/x/best.yaml: cannot write in /proc"),
        (["--export", f"{a_file}/best.yaml"], f"{a_file} is a file, not a folder"),
        (["--log-dir", "/proc/x"], "--log-dir /proc/x: cannot write in /proc"),
        (["--log-dir", f"{a_file}/runs"], f"--log-dir {a_file}/runs: {a_file} is a file"),
    ]
    for flags, message in cases:
        line = refused(capsys, tmp_path, "--algo", "ddpg", *flags)
        assert message in line


def test_an_export_over_a_folder_is_refused_with_overwrite_too(capsys, tmp_path):
    folder = tmp_path / "best.yaml"
    folder.mkdir()
    # Before: accepted with --overwrite, and the export failed after the trials.
    argv = ["--algo", "ddpg", "--export", str(folder), "--overwrite"]
    assert "is a folder: name a YAML file" in refused(capsys, tmp_path, *argv)


# 3. A grace period that would fail live trials ------------------------------------------


@pytest.mark.parametrize("grace", ["5", "10"])
def test_a_grace_period_not_above_the_heartbeat_interval_is_refused(capsys, tmp_path, grace):
    # Before: accepted; a live trial whose beat came late by a second was failed as dead.
    flags = ["--algo", "ddpg", "--heartbeat-interval", "10", "--grace-period", grace]
    line = refused(capsys, tmp_path, *flags)
    assert f"--grace-period {grace} must be larger than --heartbeat-interval 10" in line
    assert "give at least 11" in line
