"""Issue 30.19-20, hyperparameters and run records: each fault one line (``sb3-uav CMD:
error: ...``, exit 2) before anything is built or written, never a traceback at the first
update: a cloning term whose teacher reads another view than the student, a null where SB3
takes none, sizes far beyond memory, the features extractor's widths, and run record fields
of the wrong type; and the docs of the hyperparameters these touch."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import usage_error
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.learners.hyperparam_checks import (
    MAX_BATCH_SIZE,
    MAX_BUFFER_SIZE,
    MAX_N_STEPS,
    MAX_WIDTH,
    validate_hyperparams,
)
from sb3_uav.training.run import TrainingRun

TINY = ["--set", "episode_length=5", "--set", "num_sensors=3", "--set", "num_uavs=2"]
QUIET = ["--no-progress", "--quiet", "--eval-freq", "0", *TINY]
FAST = "learning_starts: 5\nbatch_size: 4\nbuffer_size: 100\npolicy_kwargs: {net_arch: [8]}\n"
"""A td3 that reaches its first update in the first 10 env steps (2 UAVs, 20 timesteps)."""


def refused_train(capsys, tmp_path: Path, algo: str, hyperparams: str) -> str:
    """The one usage line of ``sb3-uav train --algo algo`` with a ``--hyperparams`` file of
    ``hyperparams``, after checking that nothing was written."""
    path = tmp_path / "h.yaml"
    path.write_text(hyperparams)
    argv = ["train", "--algo", algo, "--hyperparams", str(path), "--out", str(tmp_path / "m")]
    line = usage_error(capsys, [*argv, "--env-steps", "10", *QUIET])
    assert line.startswith(f"sb3-uav train: error: hyperparameters of {algo}: "), line
    assert not list(tmp_path.glob("m*")), "written before the refusal"
    return line


# 1. A cloning term whose teacher reads another view than the student -------------------------

TEACHER_VIEW = "needs a teacher that reads the student's own observations, and {!r} does not"


@pytest.mark.parametrize(
    ("algo", "teacher"),
    [
        # Before: a ValueError traceback from imitation.keep_teacher_in_objective (make_model).
        ("cadtc", "auction"),
        ("cadtc", "planner"),
        ("cadtc", "auction-local"),
        ("cadtc-nosc", "planner-local"),
        ("ddpg", "auction-joint"),
        ("td3", "planner"),
    ],
)
def test_a_teacher_the_cloning_term_cannot_ask_is_one_usage_line(capsys, tmp_path, algo, teacher):
    imitation = f"imitation: {{teacher: {teacher}, bc_alpha: 2.5, bc_reference: teacher}}\n"
    line = refused_train(capsys, tmp_path, algo, imitation)
    assert TEACHER_VIEW.format(teacher) in line
    assert "use 'auction-joint' for CADTC, 'auction-local' for DDPG or TD3" in line


@pytest.mark.parametrize(
    ("algo", "imitation"),
    [
        # The teacher of the student's view, the clone as the reference, or no cloning term.
        ("cadtc", {"teacher": "auction-joint", "bc_alpha": 2.5}),
        ("ddpg", {"teacher": "auction-local", "bc_alpha": 2.5}),
        ("cadtc", {"teacher": "planner", "bc_alpha": 2.5, "bc_reference": "clone"}),
        ("cadtc", {"teacher": "auction"}),
        ("td3", {"teacher": "planner", "dagger_rounds": 2}),
    ],
)
def test_a_teacher_the_cloning_term_can_ask_passes(algo, imitation):
    validate_hyperparams(algo, {"imitation": imitation})


def test_the_teacher_is_checked_in_a_spec_given_from_python():
    from sb3_uav.imitation import ImitationSpec

    spec = ImitationSpec(teacher="auction", bc_alpha=2.5)
    with pytest.raises(ValueError, match=TEACHER_VIEW.format("auction")):
        TrainingRun(algo="cadtc", hyperparams={"imitation": spec})


def test_imitation_for_a_learner_it_cannot_warm_start_is_one_usage_line(capsys, tmp_path):
    # Before: an AssertionError traceback in make_model (TQC is no TD3).
    line = refused_train(capsys, tmp_path, "tqc", "imitation: {teacher: auction-local}\n")
    assert "imitation warm-starts the DDPG/TD3 learners cadtc, cadtc-nosc, ddpg, td3, not tqc" in (
        line
    )


# 2. A null where SB3 takes none ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("algo", "key", "default"),
    [
        # Before: a TypeError at the first update (normal_(): ... NoneType, unsupported operand).
        ("td3", "target_policy_noise", "0.2"),
        ("td3", "policy_delay", "2"),
        ("td3", "target_noise_clip", "0.5"),
        ("ddpg", "tau", "0.005"),
        ("ddpg", "gamma", "0.99"),
    ],
)
def test_a_null_sb3_does_not_take_is_one_usage_line(capsys, tmp_path, algo, key, default):
    line = refused_train(capsys, tmp_path, algo, f"{FAST}{key}: null\n")
    cls = algo.upper()
    assert (
        f"hyperparameter {key!r} is null, which {cls} does not take (null stands for the default "
        f"only where that default is null): give a value ({cls}'s default: {default})"
    ) in line


@pytest.mark.parametrize(
    ("algo", "hyperparams", "path"),
    [
        # Before: accepted, and read as false by SB3 (its default is true).
        ("ippo", {"normalize_advantage": None}, "normalize_advantage"),
        ("td3", {"policy_kwargs": {"activation_fn": None}}, "policy_kwargs.activation_fn"),
        ("td3", {"policy_kwargs": {"n_critics": None}}, "policy_kwargs.n_critics"),
        (
            "cadtc",
            {"policy_kwargs": {"features_extractor_kwargs": {"gru_hidden_size": None}}},
            "policy_kwargs.features_extractor_kwargs.gru_hidden_size",
        ),
    ],
)
def test_a_null_is_refused_at_every_level(algo, hyperparams, path):
    with pytest.raises(ValueError, match=rf"hyperparameter '{path}' is null, which \w+ does not"):
        validate_hyperparams(algo, hyperparams)


@pytest.mark.parametrize(
    ("algo", "hyperparams"),
    [
        # Null where the default is null, or a project key it unsets.
        ("td3", {"action_noise": None, "replay_buffer_kwargs": None, "updates_per_episode": None}),
        ("ippo", {"target_kl": None, "clip_range_vf": None, "minibatches": None}),
        # minibatches sets SB3's batch_size: a null batch_size is not passed on.
        ("ippo", {"batch_size": None, "minibatches": 4}),
        ("cadtc", {"policy_kwargs": {"net_arch": None, "optimizer_kwargs": None}}),
        ("cadtc", {"imitation": None, "reset_every_episodes": None}),
    ],
)
def test_a_null_where_it_is_the_default_passes(algo, hyperparams):
    validate_hyperparams(algo, hyperparams)


# 3. Sizes far beyond memory -------------------------------------------------------------------


BATCH, BUFFER = f"{MAX_BATCH_SIZE:,}", f"{MAX_BUFFER_SIZE:,}"


@pytest.mark.parametrize(
    ("algo", "hyperparams", "message"),
    [
        # Before (each): accepted, failing only at the first update or allocation.
        ("td3", {"batch_size": 10**12}, f"'batch_size' must be an integer in [1, {BATCH}]"),
        ("td3", {"buffer_size": 10**12}, f"'buffer_size' must be an integer in [1, {BUFFER}]"),
        ("ippo", {"n_steps": 10**12}, f"'n_steps' must be an integer in [1, {MAX_N_STEPS:,}]"),
        ("td3", {"n_steps": MAX_N_STEPS + 1}, "'n_steps' must be an integer in [1, "),
        ("ddpg", {"policy_kwargs": {"net_arch": [64, 10**6]}}, f"integers in [1, {MAX_WIDTH:,}]"),
        ("mappo", {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [MAX_WIDTH + 1]}}}, "net_arch"),
    ],
)  # fmt: skip
def test_a_size_far_beyond_memory_is_refused_saying_the_range(algo, hyperparams, message):
    with pytest.raises(ValueError) as refusal:
        validate_hyperparams(algo, hyperparams)
    assert message in str(refusal.value)


def test_the_largest_sizes_pass():
    validate_hyperparams("td3", {"batch_size": MAX_BATCH_SIZE, "buffer_size": MAX_BUFFER_SIZE})
    validate_hyperparams(
        "ippo", {"n_steps": MAX_N_STEPS, "policy_kwargs": {"net_arch": [MAX_WIDTH]}}
    )


def test_train_refuses_a_batch_beyond_memory_in_one_line(capsys, tmp_path):
    hyperparams = FAST.replace("batch_size: 4", "batch_size: 1000000000000")
    line = refused_train(capsys, tmp_path, "td3", hyperparams)
    assert f"'batch_size' must be an integer in [1, {MAX_BATCH_SIZE:,}], got 1000000000000" in line


# 4. The features extractor's widths -----------------------------------------------------------

EXTRACTOR = "policy_kwargs.features_extractor_kwargs."


@pytest.mark.parametrize(
    ("algo", "extractor_kwargs", "key", "what"),
    [
        # Before (each): accepted by name; a ValueError once the model is built (never in a
        # tune space's check).
        ("cadtc", {"gru_hidden_size": 0}, "gru_hidden_size", f"an integer in [1, {MAX_WIDTH:,}]"),
        ("cadtc", {"gru_hidden_size": -3}, "gru_hidden_size", "an integer in [1, "),
        ("cadtc", {"gru_hidden_size": 1.5}, "gru_hidden_size", "an integer in [1, "),
        ("cadtc", {"gru_hidden_size": 10**6}, "gru_hidden_size", "an integer in [1, "),
        ("cadtc-nosc", {"encoder_arch": [64, 0]}, "encoder_arch", "a non-empty list of layer"),
        ("cadtc", {"encoder_arch": []}, "encoder_arch", "a non-empty list of layer sizes"),
        ("cadtc", {"encoder_arch": 64}, "encoder_arch", "a non-empty list of layer sizes"),
        ("cadtc", {"encoder_arch": ["64"]}, "encoder_arch", "a non-empty list of layer sizes"),
        ("cadtc", {"skip_connection": "yes"}, "skip_connection", "true or false"),
        ("cadtc", {"observation_encoder": "gru"}, "observation_encoder", "one of ['mlp', 'sets']"),
    ],
)
def test_an_extractor_width_that_is_no_positive_int_is_refused(algo, extractor_kwargs, key, what):
    hyperparams = {"policy_kwargs": {"features_extractor_kwargs": extractor_kwargs}}
    with pytest.raises(ValueError) as refusal:
        validate_hyperparams(algo, hyperparams)
    assert f"hyperparameter '{EXTRACTOR}{key}' must be {what}" in str(refusal.value)


def test_the_sets_extractor_named_in_a_file_has_its_keys_and_widths_checked():
    # Before: a named extractor ("sets", the only way a YAML file gives one) was not looked
    # up, so neither its keys nor its values were checked.
    base = {"features_extractor_class": "sets"}
    with pytest.raises(ValueError, match=rf"'{EXTRACTOR}element_arch' must be a list of layer"):
        validate_hyperparams(
            "ddpg", {"policy_kwargs": {**base, "features_extractor_kwargs": {"element_arch": [0]}}}
        )
    with pytest.raises(ValueError, match=rf"unknown hyperparameter '{EXTRACTOR}elements_arch'"):
        validate_hyperparams(
            "ddpg", {"policy_kwargs": {**base, "features_extractor_kwargs": {"elements_arch": []}}}
        )
    validate_hyperparams(
        "ddpg", {"policy_kwargs": {**base, "features_extractor_kwargs": {"output_arch": [32]}}}
    )


# 5. Run record fields of the wrong type, on resume --------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "what"),
    [
        # Before: a TypeError traceback (tensorboard_log 3), an AttributeError one
        # (hyperparams: x), a TypeError of UAVAoIConfig.replace (scenario: x); a falsy one
        # ([]) read as "not given": the learner's defaults or the default scenario.
        ("tensorboard_log", 3, "a folder name (a string) or null, got 3 (int)"),
        ("tensorboard_log", ["runs"], "a folder name (a string) or null, got ['runs'] (list)"),
        ("hyperparams", "x", "a mapping of hyperparameters or null, got 'x' (str)"),
        ("hyperparams", [], "a mapping of hyperparameters or null, got [] (list)"),
        ("scenario", "x", "a mapping of UAVAoIConfig fields or null, got 'x' (str)"),
        ("scenario", 0, "a mapping of UAVAoIConfig fields or null, got 0 (int)"),
        ("run_id", 5, "a run id (a string) or null, got 5 (int)"),
    ],
)
def test_a_record_field_of_the_wrong_type_is_one_line_on_resume(
    capsys, tmp_path, field, value, what
):
    config = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
    record = TrainingRun(algo="ddpg", config=config, env_steps=20).to_dict()
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({**record, field: value}))
    argv = ["train", "--out", str(tmp_path / "m"), "--resume", "--no-progress", "--quiet"]
    line = usage_error(capsys, argv)
    assert line == (
        f"sb3-uav train: error: --resume: {path} does not read: run record field {field!r} "
        f"must be {what}"
    )
    assert sorted(tmp_path.iterdir()) == [path]


def test_a_record_with_null_fields_still_reads():
    record = TrainingRun(algo="ddpg", env_steps=20).to_dict()
    nulls = {"tensorboard_log": None, "hyperparams": None, "scenario": None, "run_id": None}
    assert TrainingRun.from_dict({**record, **nulls}).algo == "ddpg"


# 6. The docs of these hyperparameters ---------------------------------------------------------

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_docs_describe_critic_layer_norm_and_periodic_resets():
    text = (DOCS / "algorithms.md").read_text()
    for heading in ("`policy_kwargs.critic_layer_norm`", "`reset_every_episodes`"):
        assert any(line.startswith("## ") and heading in line for line in text.splitlines())
    # The evaluation input is the training view's (sb3_uav.policy_views), not check_model's.
    assert "ModelCheck.slot_view" in text and "observation_fn=None" not in text
    assert "sb3_uav.evaluation.check_model`): nothing" not in text


def test_docs_usage_says_what_checkpoint_freq_0_does():
    text = " ".join((DOCS / "usage.md").read_text().split())
    assert "`--checkpoint-freq 0` writes no periodic checkpoints" in text
