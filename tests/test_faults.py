"""Bad input never lies: fuzzed actions on every view of the core, and hyperparameter typos.

Every view (the batched core, the PettingZoo ParallelEnv and AEC env, the centralized
Gymnasium env, the three SB3 VecEnvs) gets drawn actions: finite ones of any size (huge ones
included), and faulty ones (NaN/inf, wrong shapes, bools, complex numbers, strings, None,
missing or unknown agents). Each step either succeeds, leaving finite state inside the area,
or raises ValueError/TypeError naming the agent, env copy or slot at fault and what was
expected, and then the whole state (generator included) is what it was before.
"""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import usage_error
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sb3_uav.envs import UAVAoIBatch, UAVAoICentralizedEnv, UAVAoIConfig, uav_aoi_v0
from stable_baselines3 import PPO

from sb3_uav.learners.hyperparam_checks import validate_hyperparams
from sb3_uav.learners.registry import LEARNERS, default_hyperparams, merge_hyperparams
from sb3_uav.vec_env import make_cadtc_vec_env, make_centralized_vec_env, make_uav_vec_env

CONFIG = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=3)
N = CONFIG.num_uavs
COPIES = 2  # env copies of the core and the VecEnvs (the PettingZoo and Gymnasium views: 1)
FUZZ = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow],
}
LARGEST = float(np.finfo(np.float64).max)
any_finite = st.floats(-LARGEST, LARGEST, allow_nan=False, allow_infinity=False)
# Mostly ordinary actions, some far outside the unit disc.
action_values = st.one_of(st.floats(-2.0, 2.0), any_finite)

FAULTS = ("none", "nan", "inf", "dtype", "shape", "null", "missing", "extra", "not_a_dict")
DTYPES = (bool, complex, str, object)


@dataclass(frozen=True)
class Fault:
    """One drawn step input: a fault (``"none"``: a valid step) at copy ``copy``, UAV ``uav``."""

    kind: str
    copy: int
    uav: int
    dtype: type = bool
    shape_change: int = 0


@st.composite
def step_inputs(draw, dict_view: bool) -> tuple[np.ndarray, Fault]:
    kinds = FAULTS if dict_view else FAULTS[:6]
    # Valid steps weigh more, so episodes end (and VecEnvs auto-reset) within an example.
    fault = Fault(
        kind=draw(st.sampled_from(("none", "none", *kinds))),
        copy=draw(st.integers(0, COPIES - 1)),
        uav=draw(st.integers(0, N - 1)),
        dtype=draw(st.sampled_from(DTYPES)),
        shape_change=draw(st.integers(0, 2)),
    )
    return draw(arrays(np.float64, (COPIES, N, 2), elements=action_values)), fault


def reshaped(array: np.ndarray, change: int) -> np.ndarray:
    """``array`` with a wrong shape: an extra column, a missing axis or an extra axis."""
    if change == 0:
        return np.concatenate([array, array[..., :1]], axis=-1)
    if change == 1:
        return array[..., 0]
    return array[None]


def faulty(array: np.ndarray, fault: Fault, whole: bool) -> Any:
    """``array`` with ``fault`` applied at (copy, uav) (the whole array for dtype and shape
    faults of the array views, ``whole``)."""
    array = array.copy()
    if fault.kind == "nan":
        array[fault.copy, fault.uav, 1] = np.nan
    elif fault.kind == "inf":
        array[fault.copy, fault.uav, 0] = -np.inf
    if not whole:
        return array
    if fault.kind == "dtype":
        return array.astype(fault.dtype)
    if fault.kind == "shape":
        return reshaped(array, fault.shape_change)
    if fault.kind == "null":
        return None
    return array


def agent_action(row: np.ndarray, fault: Fault) -> Any:
    """One agent's action with ``fault`` applied (the faulty agent of a dict view)."""
    if fault.kind == "dtype":
        return row.astype(fault.dtype)
    if fault.kind == "shape":
        return reshaped(row, fault.shape_change)
    if fault.kind == "null":
        return None
    return row


def core_state(core: UAVAoIBatch) -> dict[str, Any]:
    """Everything a step changes, copied (the generator's state included)."""
    return {
        "uav_positions_m": core.uav_positions_m.copy(),
        "sensor_positions_m": core.sensor_positions_m.copy(),
        "aoi_slots": core.aoi_slots.copy(),
        "remaining_bits": core.remaining_bits.copy(),
        "shadow_remaining_bits": core.shadow_remaining_bits.copy(),
        "time_step": core.time_step,
        "needs_reset": core._needs_reset,
        "rng": core.np_random.bit_generator.state,
    }


def assert_sound(core: UAVAoIBatch) -> None:
    """No NaN anywhere and every UAV inside the area."""
    area = core.config.area_size_m
    for name in ("uav_positions_m", "sensor_positions_m", "remaining_bits", "shadow_aoi_slots"):
        assert np.all(np.isfinite(getattr(core, name))), name
    assert np.all((core.uav_positions_m >= 0) & (core.uav_positions_m <= area))
    assert np.all(core.aoi_slots >= 1)


# -- one adapter per view ----------------------------------------------------------------------
class View:
    """A view under test: builds it, feeds a drawn input and says what the error must name."""

    dict_view = False
    copies = 1

    def __init__(self) -> None:
        self.env = self.build()
        self.core: UAVAoIBatch = self.core_of(self.env)
        self.reset()

    def build(self) -> Any:
        raise NotImplementedError

    def core_of(self, env: Any) -> UAVAoIBatch:
        return env.core

    def reset(self) -> None:
        self.env.reset(seed=0)

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        """Step with ``actions`` ``(COPIES, N, 2)`` (the first ``copies`` rows) and ``fault``."""
        raise NotImplementedError

    def finished(self) -> bool:
        return self.core._needs_reset

    def expected(self, fault: Fault) -> str:
        """A regex the error message must match."""
        raise NotImplementedError


def shape_text(shape: tuple[int, ...]) -> str:
    return re.escape(str(tuple(shape)))


class CoreView(View):
    copies = COPIES

    def build(self) -> UAVAoIBatch:
        return UAVAoIBatch(CONFIG, num_envs=COPIES)

    def core_of(self, env: UAVAoIBatch) -> UAVAoIBatch:
        return env

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        self.env.step(faulty(actions, fault, whole=True))

    def expected(self, fault: Fault) -> str:
        if fault.kind in ("nan", "inf"):
            return rf"action of UAV {fault.uav} in env {fault.copy} is not finite"
        if fault.kind == "shape":
            return rf"actions must have shape {shape_text((COPIES, N, 2))}"
        return rf"actions must be real numbers of shape {shape_text((COPIES, N, 2))}"


class ParallelView(View):
    dict_view = True

    def build(self) -> Any:
        return uav_aoi_v0.parallel_env(CONFIG)

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        rows = faulty(actions, fault, whole=False)[0]
        agent = f"uav_{fault.uav}"
        given_actions: Any = {f"uav_{n}": rows[n] for n in range(N)}
        if fault.kind in ("dtype", "shape", "null"):
            given_actions[agent] = agent_action(rows[fault.uav], fault)
        elif fault.kind == "missing":
            del given_actions[agent]
        elif fault.kind == "extra":
            given_actions["uav_9"] = rows[0]
        elif fault.kind == "not_a_dict":
            given_actions = [rows[n] for n in range(N)]
        self.env.step(given_actions)

    def expected(self, fault: Fault) -> str:
        agent = f"uav_{fault.uav}"
        return {
            "nan": rf"action of {agent} is not finite",
            "inf": rf"action of {agent} is not finite",
            "dtype": rf"action of {agent} must be real numbers of shape \(2,\)",
            "null": rf"action of {agent} must be real numbers of shape \(2,\)",
            "shape": rf"action of {agent} must have shape \(2,\)",
            "missing": rf"missing actions for agents \['{agent}'\]",
            "extra": r"unknown or finished agents \['uav_9'\]",
            "not_a_dict": r"actions must be a dict mapping each agent .* shape \(2,\)",
        }[fault.kind]


class AECView(View):
    """Agents act in turn; a fault is given by the faulty agent, after the earlier ones."""

    def build(self) -> Any:
        return uav_aoi_v0.env(CONFIG)

    def core_of(self, env: Any) -> UAVAoIBatch:
        return env.unwrapped.core

    def reset(self) -> None:
        self.env.reset(seed=0)

    def finished(self) -> bool:
        return not self.env.agents or all(self.env.truncations.values())

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        rows = faulty(actions, fault, whole=False)[0]
        if fault.kind == "none":
            for n in range(N):
                self.env.step(rows[n])
            return
        for n in range(fault.uav):
            self.env.step(rows[n])
        state = core_state(self.core)
        try:
            self.env.step(agent_action(rows[fault.uav], fault))
        except (ValueError, TypeError):
            assert self.env.agent_selection == f"uav_{fault.uav}"  # the same agent acts again
            for key, value in state.items():
                np.testing.assert_equal(core_state(self.core)[key], value, err_msg=key)
            # The env stays usable: the agent steps with a good action, the rest follow.
            for _ in range(fault.uav, N):
                self.env.step(np.zeros(2))
            raise

    def expected(self, fault: Fault) -> str:
        return ParallelView.expected(self, fault)


class CentralizedView(View):
    def build(self) -> Any:
        return UAVAoICentralizedEnv(CONFIG)

    def core_of(self, env: Any) -> UAVAoIBatch:
        return env.parallel_env.core

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        self.env.step(faulty(actions[:1], fault, whole=True)[0] if fault.kind != "null" else None)

    def expected(self, fault: Fault) -> str:
        if fault.kind in ("nan", "inf"):
            return rf"action of uav_{fault.uav} is not finite"
        if fault.kind == "shape":
            return rf"joint action must have shape {shape_text((N, 2))}"
        return rf"joint action must be real numbers of shape {shape_text((N, 2))}"


class VecView(View):
    copies = COPIES
    factory: Any = None
    per_agent = True

    def build(self) -> Any:
        return type(self).factory(CONFIG, n_envs=COPIES, seed=0)

    def reset(self) -> None:
        self.env.reset()

    def finished(self) -> bool:
        return False  # the VecEnv resets itself

    def slot_actions(self, joint: Any) -> Any:
        return joint.reshape(-1, *joint.shape[2:]) if self.per_agent else joint

    def step(self, actions: np.ndarray, fault: Fault) -> None:
        joint = faulty(actions, fault, whole=False)
        slots = self.slot_actions(joint)
        if fault.kind == "dtype":
            slots = slots.astype(fault.dtype)
        elif fault.kind == "shape":
            slots = reshaped(slots, fault.shape_change)
        elif fault.kind == "null":
            slots = None
        self.env.step(slots)

    def expected(self, fault: Fault) -> str:
        shape = shape_text((self.env.num_envs, *self.env.action_space.shape))
        if fault.kind in ("nan", "inf"):
            slot = fault.copy * N + fault.uav if self.per_agent else fault.copy
            return rf"action of slot {slot} \(copy {fault.copy}, uav_{fault.uav}\) is not finite"
        if fault.kind == "shape":
            return rf"must have shape .*{shape}"
        return rf"actions must be real numbers \(floats or integers\) of shape {shape}"


class LocalVecView(VecView):
    factory = staticmethod(make_uav_vec_env)


class JointVecView(VecView):
    factory = staticmethod(make_cadtc_vec_env)


class CentralizedVecView(VecView):
    factory = staticmethod(make_centralized_vec_env)
    per_agent = False


VIEWS = {
    "core": CoreView,
    "parallel": ParallelView,
    "aec": AECView,
    "centralized": CentralizedView,
    "vec-local": LocalVecView,
    "vec-joint": JointVecView,
    "vec-centralized": CentralizedVecView,
}


def play(view: View, inputs: list[tuple[np.ndarray, Fault]]) -> None:
    """Feed ``inputs`` in turn, checking each outcome (resetting finished episodes)."""
    for actions, fault in inputs:
        fault = replace(fault, copy=min(fault.copy, view.copies - 1))
        event(f"fault: {fault.kind}")  # shown by pytest --hypothesis-show-statistics
        if view.finished():
            view.reset()
        before = core_state(view.core)
        time_step = view.core.time_step
        try:
            view.step(actions, fault)
        except (ValueError, TypeError) as error:
            assert fault.kind != "none", f"a valid step was refused: {error}"
            assert re.search(view.expected(fault), str(error)), (fault, str(error))
            if not isinstance(view, AECView):  # (the AEC view checks this itself, then steps)
                after = core_state(view.core)
                for key, value in before.items():
                    np.testing.assert_equal(after[key], value, err_msg=f"{key} after {fault}")
        else:
            assert fault.kind == "none", f"{fault} was accepted"
            assert view.core.time_step in (time_step + 1, 0)  # 0: a VecEnv's auto-reset
        assert_sound(view.core)


@pytest.mark.parametrize("name", sorted(VIEWS))
@settings(max_examples=40, **FUZZ)
@given(data=st.data())
def test_every_view_refuses_bad_actions_by_name_and_changes_nothing(name, data):
    view_class = VIEWS[name]
    inputs = data.draw(st.lists(step_inputs(view_class.dict_view), min_size=1, max_size=6))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow or invalid value
        play(view_class(), inputs)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(VIEWS))
@settings(max_examples=400, **FUZZ)
@given(data=st.data())
def test_every_view_under_long_fuzzing(name, data):
    view_class = VIEWS[name]
    inputs = data.draw(st.lists(step_inputs(view_class.dict_view), min_size=1, max_size=12))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        play(view_class(), inputs)


# -- hyperparameter typos ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("algo", "hyperparams", "match"),
    [
        # Before: TypeError "DDPG.__init__() got an unexpected keyword argument 'learning_rat'".
        (
            "ddpg",
            {"learning_rat": 1e-3},
            r"unknown hyperparameter 'learning_rat' \(not an "
            r"argument of DDPG\); did you mean 'learning_rate'",
        ),
        # Before: TypeError from CADTCExtractor.__init__ deep inside the policy's construction.
        (
            "cadtc",
            {"policy_kwargs": {"features_extractor_kwargs": {"gru_hiden_size": 32}}},
            r"'policy_kwargs.features_extractor_kwargs.gru_hiden_size' \(not an argument of "
            r"CADTCExtractor\); did you mean 'gru_hidden_size'",
        ),
        # Before: accepted, then a TypeError from torch's optimizer at the first update.
        (
            "td3",
            {"learning_rate": "fast"},
            r"'learning_rate' must be a finite number > 0 or a "
            r"schedule \(a callable\), got 'fast'",
        ),
        ("ddpg", {"policy_delay": 2}, r"'policy_delay' \(not an argument of DDPG\)"),
        ("matd3", {"policy_delai": 2}, r"'policy_delai' .*MATD3.*did you mean 'policy_delay'"),
        (
            "cadtc-nosc",
            {"policy_kwargs": {"critic_observatoin": "joint"}},
            r"'policy_kwargs.critic_observatoin' \(not an argument of CADTCnoSCPolicy\); did you "
            r"mean 'critic_observation'",
        ),
        ("ddpg", {"policy_kwargs": {"net_arc": [64]}}, r"did you mean 'net_arch'"),
        (
            "ddpg",
            {"policy_kwargs": {"features_extractor_kwargs": {"size": 3}}},
            r"'policy_kwargs.features_extractor_kwargs.size' \(not an argument of "
            r"FlattenExtractor\) \(FlattenExtractor takes none\)",
        ),
        ("ddpg", {"batch_size": 0}, r"'batch_size' must be an integer in \[1, 1,048,576\], got 0"),
        ("ddpg", {"batch_size": 256.0}, r"'batch_size' must be an integer in \[1, .*, got 256.0"),
        ("ddpg", {"buffer_size": True}, r"'buffer_size' must be an integer in \[1, .*, got True"),
        ("ddpg", {"gamma": 1.5}, r"'gamma' must be a finite number in \[0.0, 1.0\], got 1.5"),
        ("ddpg", {"tau": "0.01"}, r"'tau' must be a finite number in \[0.0, 1.0\]"),
        ("ddpg", {"train_freq": [1, "stp"]}, r"'train_freq' must be an integer >= 1 or \[n"),
        ("ddpg", {"learning_starts": -1}, r"'learning_starts' must be an integer >= 0"),
        (
            "ddpg",
            {"updates_per_episode": 0},
            r"'updates_per_episode' must be a finite number in "
            r"\(0.0, inf\)",
        ),
        (
            "ddpg",
            {"updates_per_episode": 1, "train_freq": 4},
            r"updates_per_episode replaces \['train_freq'\]",
        ),
        (
            "ddpg",
            {"policy_kwargs": {"net_arch": [64, "wide"]}},
            r"'policy_kwargs.net_arch' must "
            r"be a list of layer sizes",
        ),
        (
            "ddpg",
            {"policy_kwargs": {"activation_fn": "relu6"}},
            r"'policy_kwargs.activation_fn' "
            r"must be one of \['elu', 'leaky_relu', 'relu', 'tanh'\]",
        ),
        ("ddpg", {"policy_kwargs": [64, 64]}, r"'policy_kwargs' must be a mapping"),
        (
            "ddpg",
            {"action_noise": {"type": "gaussian"}},
            r"'action_noise' must be a mapping with "
            r"type in \['normal', 'ornstein_uhlenbeck'\]",
        ),
        (
            "ddpg",
            {"action_noise": {"type": "normal", "sigma": "high"}},
            r"'action_noise.sigma' must be a finite number in \[0.0, inf\), got 'high'",
        ),
        (
            "ddpg",
            {"action_noise": {"type": "normal", "decay_episode": 10}},
            r"'action_noise.decay_episode' .*did you mean 'decay_episodes'",
        ),
        ("ddpg", {"policy": "MlpPolicy"}, r"'policy' is set by the learner 'ddpg'"),
    ],
)
def test_hyperparameter_mistakes_are_named_with_a_close_match(algo, hyperparams, match):
    with pytest.raises(ValueError, match=rf"hyperparameters of {algo}: .*{match}"):
        validate_hyperparams(algo, merge_hyperparams(default_hyperparams(algo), hyperparams))


def test_every_problem_is_reported_at_once():
    with pytest.raises(ValueError) as error:
        validate_hyperparams("td3", {"learning_rat": 1e-3, "batch_size": -2, "gama": 0.9})
    message = str(error.value)
    assert "'learning_rat'" in message and "'batch_size'" in message and "'gama'" in message


def test_keys_the_caller_passes_itself_are_reserved():
    validate_hyperparams("ddpg", {"seed": 3, "device": "cpu"})  # constructor arguments
    with pytest.raises(ValueError, match=r"'seed' is given by sb3-uav itself"):
        validate_hyperparams("ddpg", {"seed": 3}, reserved=("seed", "device"))


def test_an_unknown_learner_is_named():
    with pytest.raises(ValueError, match=r"unknown learner 'dqn'"):
        validate_hyperparams("dqn", {})


def test_the_shipped_hyperparameters_are_valid():
    from importlib import resources

    data = resources.files("sb3_uav").joinpath("hyperparams")
    literal = yaml.safe_load(data.joinpath("regimes/paper-literal.yaml").read_text())
    presets = yaml.safe_load(data.joinpath("benchmark_presets.yaml").read_text())
    for algo in LEARNERS:
        defaults = default_hyperparams(algo)
        validate_hyperparams(algo, defaults)
        if LEARNERS[algo].algorithm is PPO:
            # On-policy: the regime files and presets' noise are the off-policy learners'.
            with pytest.raises(ValueError, match="unknown hyperparameter 'train_freq'"):
                validate_hyperparams(algo, merge_hyperparams(defaults, literal))
            continue
        validate_hyperparams(algo, merge_hyperparams(defaults, literal))
        for preset in presets.values():
            changes = (preset.get("hyperparams") or {}).get("common") or {}
            validate_hyperparams(algo, merge_hyperparams(defaults, changes))
    # Schedules and SB3's own objects pass: the data may hold more than YAML can.
    validate_hyperparams("ddpg", {"learning_rate": lambda progress: 1e-3 * progress})


# One clear line, checked before any work starts ----------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["evaluate", "--policy", "greedy", "--set", "num_uavs=1", "--message-loss", "0.3"],
            "this scenario exchanges no message",
        ),
        (
            ["evaluate", "--policy", "greedy", "--message-delay", "99999999999999999999"],
            "no message would arrive",
        ),
        (
            ["transfer", "--heuristics", "greedy", "--sensors-per-uav", "inf", "--out", "x"],
            "--sensors-per-uav: must be a finite number > 0, got inf",
        ),
    ],
)
def test_silent_accepts_and_tracebacks_are_one_usage_line(capsys, argv, message):
    from sb3_uav.cli import commands as cli

    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert message in error and "Traceback" not in error


@pytest.mark.parametrize("kind", ["zip-folder", "checkpoints-file", "transfer-out-file"])
def test_outputs_of_the_wrong_kind_are_refused_before_anything_runs(tmp_path, capsys, kind):
    from sb3_uav.cli import commands as cli

    if kind == "zip-folder":
        (tmp_path / "run.zip").mkdir()
        argv, message = ["train", "--algo", "ddpg", "--out", str(tmp_path / "run")], "a folder"
    elif kind == "checkpoints-file":
        (tmp_path / "run_checkpoints").write_text("")
        argv = ["train", "--algo", "ddpg", "--out", str(tmp_path / "run")]
        message = "it is a file, not a folder"
    else:
        (tmp_path / "out").write_text("")
        argv = ["transfer", "--heuristics", "greedy", "--out", str(tmp_path / "out")]
        message = "is a file: name a folder"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    # Nothing trained, nothing written beside.
    assert not (tmp_path / "run.yaml").exists()


@pytest.mark.parametrize("recorded", ["5", "[1]", "{loss: 2}", "{delay: 1}"])
def test_a_bad_recorded_message_channel_is_one_usage_line(tmp_path, capsys, recorded):
    import shutil

    from sb3_uav.cli import commands as cli

    shipped = Path(__file__).resolve().parents[1] / "docs/benchmark-data/imitation/models"
    for suffix in (".zip", ".yaml"):
        shutil.copy(shipped / f"cadtc_lam0.5_seed0{suffix}", tmp_path / f"m{suffix}")
    record = tmp_path / "m.yaml"
    record.write_text(f"message_channel: {recorded}\n" + record.read_text())
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--model", str(tmp_path / "m.zip"), "--episodes", "1"])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert "message_channel" in error or "MessageChannel" in error
    assert "Traceback" not in error


# Bad files and runaway costs: one line each, before any work (issue 22) -----------------------

SHIPPED_BENCHMARK = Path(__file__).resolve().parents[1] / "docs/benchmark-data"
TABLES = ("results.csv", "episodes.csv", "curves.csv")


@pytest.mark.parametrize(
    ("line", "message"),
    [
        # Before: TypeError "'int' object is not iterable".
        ("learners: 5", "learners must be a list of learner names, got 5 (int)"),
        ("seeds: 7", "seeds must be a list of integers >= 0, got 7 (int)"),
        ("heuristics: 3", "heuristics must be a list of heuristic names, got 3 (int)"),
        # Before: taken apart into its characters: "every aoi_weight ..., got x".
        ('aoi_weights: "x"', "aoi_weights must be a list of numbers in [0, 1], got 'x' (str)"),
        # Before: taken as its keys.
        ("seeds: {a: 1}", "seeds must be a list of integers >= 0, got {'a': 1} (dict)"),
        # Before: TypeError "unhashable type: 'list'".
        ("learners: [[ddpg]]", "learners must be a list of learner names, got ['ddpg'] (list) in"),
        ("seeds: [[0]]", "seeds must be a list of integers >= 0, got [0] (list) in it"),
        ("aoi_weights: [[1]]", "aoi_weights must be a list of numbers in [0, 1], got [1] (list)"),
        ("aoi_weights: [true]", "aoi_weights must be a list of numbers in [0, 1], got True"),
        ("env_steps: [1]", "env_steps must be an integer >= 1, got [1]"),
        # Before: named "every aoi_weight".
        ("curve_aoi_weight: x", "curve_aoi_weight must be a number in [0, 1], got 'x' (str)"),
        # Before: accepted as no scenario / no hyperparameters.
        ("scenario: 0", "scenario must be a mapping of UAVAoIConfig fields"),
        ("hyperparams: ''", "hyperparams must map 'common' or learner names to SB3 kwargs, got"),
        # Before: TypeError "keywords must be strings".
        ("scenario: {1: 2}", "scenario must be a mapping of UAVAoIConfig fields"),
        # Before: TypeError "'<' not supported between instances of 'str' and 'int'".
        ("7: x\ncolour: red", "unknown keys [7, 'colour']"),
        # Before: TypeError "unhashable type: 'list'" (the line replaces ``base: quick``).
        ("base: [quick]", "base ['quick'] is not a built-in preset"),
    ],
)
def test_preset_fields_of_the_wrong_type_are_one_usage_line(tmp_path, capsys, line, message):
    preset = tmp_path / "my.yaml"
    preset.write_text(line + "\n" if line.startswith("base:") else f"base: quick\n{line}\n")
    out = tmp_path / "out"
    error = usage_error(capsys, ["benchmark", "--preset", str(preset), "--out", str(out)])
    assert error.startswith("sb3-uav benchmark: error: --preset: ") and message in error
    assert not out.exists()


def _replot_folder(folder: Path) -> Path:
    """A benchmark folder to redraw: the shipped record and summary, the first rows of the
    shipped tables, and an old ``table.md`` that a refused redraw must leave as it is."""
    import shutil

    folder.mkdir(exist_ok=True)
    for name in ("preset.yaml", "summary.json"):
        shutil.copy(SHIPPED_BENCHMARK / name, folder / name)
    for name in TABLES:
        lines = (SHIPPED_BENCHMARK / name).read_text(encoding="utf-8").splitlines(keepends=True)
        (folder / name).write_text("".join(lines[:4]), encoding="utf-8")
    (folder / "table.md").write_text("old table\n")
    return folder


def _without_late_layouts(text: str) -> str:
    """episodes.csv with cadtc's seed 1 evaluated on 2 of the layouts, its seed 0 on 3."""
    lines = text.splitlines(keepends=True)
    return "".join(line for line in lines if not line.startswith("cadtc,0.5,1,2,"))


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        # Before: ValueError "'cadtc' is not in list" from the figures (twice).
        ("results.csv", "a,b\n1,2\n", "results.csv is not a table of this benchmark: its header"),
        ("results.csv", "", "results.csv is empty: it has no header line"),
        # Before: UnicodeDecodeError.
        ("episodes.csv", bytes(range(128, 256)), "episodes.csv is not a CSV table: it is not"),
        # Before: accepted: figures and table.md redrawn from no layout at all.
        (
            "episodes.csv",
            b"method\0,seed\n",
            r"episodes.csv is not a (CSV table|table of this benchmark)",
        ),
        # Before: ValueError "invalid literal for int() with base 10: ''" (a row cut off).
        ("curves.csv", "cut", r"curves.csv line 4: \d+ cells for the 19 columns of the header"),
        # Before: ValueError "invalid literal for int() with base 10: 'many'".
        ("results.csv", "cell", "results.csv line 2: aoi_weight must be a number, got 'many'"),
        # Before: ValueError from plot_data (the seeds' layouts differ).
        ("episodes.csv", "fewer", "the tables do not fit together: cadtc at aoi_weight=0.5"),
        # Before: json.decoder.JSONDecodeError.
        ("summary.json", "{", "summary.json is not a benchmark's summary"),
    ],
)
def test_replot_over_a_bad_table_is_one_usage_line_and_keeps_the_old_outputs(
    tmp_path, capsys, name, content, message
):
    folder = _replot_folder(tmp_path / "bench")
    path = folder / name
    if content == "cut":
        text = path.read_text()
        path.write_text(text[: text.rindex("\n", 0, -1) + 40])
    elif content == "cell":
        path.write_text(path.read_text().replace(",learner,0.5,", ",learner,many,", 1))
    elif content == "fewer":
        path.write_text(_without_late_layouts((SHIPPED_BENCHMARK / name).read_text()))
        for other in ("results.csv", "curves.csv"):
            (folder / other).write_text((SHIPPED_BENCHMARK / other).read_text())
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    error = usage_error(capsys, ["benchmark", "--replot", "--out", str(folder)])
    assert error.startswith("sb3-uav benchmark: error: --replot: ")
    assert re.search(message, error), error
    assert str(folder if content == "fewer" else path) in error
    assert (folder / "table.md").read_text() == "old table\n"
    assert not any((folder / figure).exists() for figure in ("fig4_pareto.png",))


@pytest.mark.parametrize("flag", ["--storage", "--study-name"])
@pytest.mark.parametrize("value", ["", "  "])
def test_an_empty_storage_or_study_name_is_refused_not_run_locally(tmp_path, capsys, flag, value):
    # Before: --storage "" ran the whole benchmark locally without a word.
    out = tmp_path / "out"
    error = usage_error(capsys, ["benchmark", flag, value, "--out", str(out)])
    assert f"argument {flag}: must not be empty, got {value!r}: leave the flag out" in error
    assert not out.exists()


@pytest.mark.parametrize(
    ("config", "episodes", "batch_size", "refused"),
    [
        # Before: RuntimeError from torch, asked for 800 GB of indices, after the recording.
        (UAVAoIConfig(), 384, 100_000_000_000, True),
        (UAVAoIConfig(num_uavs=2, episode_length=5), 2, 21, True),
        (UAVAoIConfig(num_uavs=2, episode_length=5), 2, 20, False),
        (UAVAoIConfig(), 384, 1024, False),
    ],
)
def test_an_imitation_batch_larger_than_the_demonstrations_is_refused(
    config, episodes, batch_size, refused
):
    from sb3_uav.imitation import ImitationSpec

    spec = ImitationSpec(episodes=episodes, batch_size=batch_size)
    if not refused:
        spec.check_batch(config)
        return
    samples = episodes * config.num_uavs * config.episode_length
    with pytest.raises(ValueError, match=rf"imitation.batch_size {batch_size:,} exceeds the "):
        spec.check_batch(config)
    # The training command refuses it before building anything.
    with pytest.raises(ValueError, match=rf"at most {samples:,}, or record more episodes"):
        from sb3_uav.training.run import TrainingRun

        TrainingRun(
            algo="ddpg",
            config=config,
            hyperparams={"imitation": {"episodes": episodes, "batch_size": batch_size}},
        )


def test_an_imitation_batch_of_1e11_is_one_usage_line_in_train(tmp_path, capsys):
    hyperparams = tmp_path / "warm.yaml"
    hyperparams.write_text("imitation: {episodes: 1, batch_size: 100000000000}\n")
    out = tmp_path / "run"
    argv = ["train", "--algo", "ddpg", "--hyperparams", str(hyperparams), "--out", str(out)]
    error = usage_error(capsys, [*argv, "--set", "num_uavs=2", "--set", "episode_length=5"])
    assert "imitation.batch_size 100,000,000,000 exceeds the 10 samples" in error
    assert not list(tmp_path.glob("run*"))


def _model_files(tmp_path: Path) -> dict[str, Path]:
    import zipfile

    folder = tmp_path / "folder"
    folder.mkdir()
    # A real model's ``data`` (so the learner is found) without its ``policy.pth``.
    shipped = SHIPPED_BENCHMARK / "imitation/models/cadtc_lam0.5_seed0.zip"
    with zipfile.ZipFile(shipped) as archive:
        data = archive.read("data")
    no_policy = tmp_path / "no_policy.zip"
    with zipfile.ZipFile(no_policy, "w") as archive:
        archive.writestr("data", data)
    text = tmp_path / "text.zip"
    text.write_text("not a zip\n")
    return {"folder": folder, "no-policy": no_policy, "not-a-zip": text}


@pytest.mark.parametrize("command", ["evaluate", "transfer"])
@pytest.mark.parametrize(
    ("kind", "message"),
    [
        # Before: IsADirectoryError (evaluate) / "[Errno 21] Is a directory" (transfer).
        ("folder", "it is a folder, not a saved model: name the NAME.zip"),
        # Before: SB3's "Names of parameters do not match agents' parameters" (from a
        # KeyError), after SB3 had read the zip.
        ("no-policy", "the zip has no policy.pth, so it is not a saved Stable-Baselines3"),
        # Before: one line already ("is not a Stable-Baselines3 model file"), now checked
        # with the others before loading.
        ("not-a-zip", "not a zip file (File is not a zip file), so not a saved model"),
    ],
)
def test_a_model_that_is_a_folder_or_another_zip_is_one_usage_line(
    tmp_path, capsys, command, kind, message
):
    path = _model_files(tmp_path)[kind]
    argv = [command, "--model", str(path)]
    if command == "transfer":
        argv += ["--heuristics", "none", "--out", str(tmp_path / "out")]
    error = usage_error(capsys, argv)
    where = f"--model {path}: " if command == "evaluate" else f"--model {path}: cannot load it: "
    assert where + message in error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("changes", "episodes"),
    [
        # Before: no output for hours (about 8 s per episode at K = 200).
        (["num_sensors=1000"], 100),
        (["num_uavs=100", "num_sensors=200"], 100),
        (["num_sensors=200"], 100),
    ],
)
def test_a_planner_run_estimated_over_10_minutes_is_refused(capsys, changes, episodes):
    from sb3_uav.baselines.planner import LONG_PLANNER_SECONDS, planner_seconds
    from sb3_uav.evaluation import MAX_ENVS_PER_BATCH

    sets = [arg for change in changes for arg in ("--set", change)]
    argv = ["evaluate", "--policy", "planner", "--episodes", str(episodes), *sets]
    error = usage_error(capsys, argv)
    assert "--policy planner: the planner needs about" in error
    assert "give --allow-long to run it anyway" in error
    values = {key: int(value) for key, value in (change.split("=") for change in changes)}
    seconds = planner_seconds(UAVAoIConfig(**values), episodes, MAX_ENVS_PER_BATCH)
    assert seconds > LONG_PLANNER_SECONDS


@pytest.mark.parametrize(
    ("length", "team", "sensors", "measured"),
    # docs/performance.md, "Planner and bound cost": CPU s per episode, two per batch, the
    # mean of the busy and the idle measurement.
    [(25, 3, 10, 0.301), (25, 5, 20, 0.540), (50, 3, 10, 0.925), (25, 10, 10, 1.107),
     (25, 5, 40, 0.987)],
)  # fmt: skip
def test_the_planner_estimate_follows_the_measured_cost(length, team, sensors, measured):
    from sb3_uav.baselines.planner import planner_seconds

    config = UAVAoIConfig(num_uavs=team, num_sensors=sensors, episode_length=length)
    assert planner_seconds(config, 2, max_batch=2) / 2 == pytest.approx(measured, rel=0.2)


def test_the_planner_estimate_is_printed_before_a_short_run(capsys):
    from sb3_uav.cli import commands as cli

    small = ["--set", "num_uavs=2", "--set", "num_sensors=4", "--set", "episode_length=10"]
    argv = ["evaluate", "--policy", "planner", "--episodes", "1", "--no-progress", "--no-bound"]
    assert cli.main([*argv, *small, "--json"]) == 0
    captured = capsys.readouterr()
    assert "note: the planner needs about" in captured.err
    assert "for 1 episode at N=2, K=4, T=10" in captured.err
    assert json.loads(captured.out)["policy"] == "planner"


# Fuzzed files: they load, or fail with one BenchmarkError ---------------------------------

yaml_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(alphabet="ab01 .-:[]{}", max_size=6),
    st.sampled_from(["ddpg", "greedy", "quick", "reward_mode", "common"]),
)
yaml_values = st.recursive(
    yaml_leaf,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(
            st.one_of(st.text(alphabet="abc_", max_size=4), st.integers()), inner, max_size=3
        )
    ),
    max_leaves=6,
)
PRESET_FIELDS = (
    "description", "small_budget", "learners", "heuristics", "aoi_weights", "seeds",
    "env_steps", "n_envs", "learning_starts_env_steps", "eval_episodes", "eval_seed",
    "curve_every_env_steps", "curve_episodes", "curve_aoi_weight",
    "checkpoint_every_env_steps", "tensorboard", "scenario", "hyperparams", "overrides",
    "base", "name",
)  # fmt: skip


@settings(max_examples=30, **FUZZ)
@given(fields=st.dictionaries(st.sampled_from(PRESET_FIELDS), yaml_values, min_size=1, max_size=3))
def test_fuzzed_preset_fields_load_or_raise_one_benchmark_error(tmp_path_factory, fields):
    from sb3_uav.benchmark import BenchmarkError, BenchmarkPreset, load_preset

    path = tmp_path_factory.mktemp("preset") / "my.yaml"
    path.write_text(yaml.safe_dump({"base": "quick", **fields}), encoding="utf-8")
    try:
        preset = load_preset(path)
    except BenchmarkError as error:
        assert "\n" not in str(error).strip()
        event(str(error)[:60])
    else:
        assert isinstance(preset, BenchmarkPreset)


@st.composite
def damaged_tables(draw) -> tuple[str, bytes]:
    """A table name and a damaged copy of its content: cut, overwritten, lines dropped or
    duplicated, or bytes of its own."""
    name = draw(st.sampled_from(TABLES))
    lines = (SHIPPED_BENCHMARK / name).read_bytes().splitlines(keepends=True)[:5]
    text = b"".join(lines)
    damage = draw(st.sampled_from(["cut", "overwrite", "drop", "repeat", "random"]))
    if damage == "cut":
        text = text[: draw(st.integers(0, len(text)))]
    elif damage == "overwrite":
        start = draw(st.integers(0, len(text)))
        text = text[:start] + draw(st.binary(max_size=8)) + text[start + 8 :]
    elif damage == "drop":
        index = draw(st.integers(0, len(lines) - 1))
        text = b"".join(lines[:index] + lines[index + 1 :])
    elif damage == "repeat":
        index = draw(st.integers(0, len(lines) - 1))
        text = b"".join(lines[: index + 1] + lines[index:])
    else:
        text = draw(st.binary(max_size=64))
    return name, text


@settings(max_examples=30, **FUZZ)
@given(damaged=damaged_tables())
def test_fuzzed_results_tables_load_or_raise_one_benchmark_error(tmp_path_factory, damaged):
    from sb3_uav.benchmark import BenchmarkError, load_results

    name, content = damaged
    folder = _replot_folder(tmp_path_factory.mktemp("bench"))
    (folder / name).write_bytes(content)
    try:
        loaded = load_results(folder)
    except BenchmarkError as error:
        assert "\n" not in str(error).strip()
        assert name in str(error)
        event(str(error).partition(": ")[2][:30])
    else:
        assert all(isinstance(row["method"], str) and row["method"] for row in loaded.results)


IMITATION_FIELDS = (
    "teacher", "episodes", "gradient_steps", "batch_size", "learning_rate",
    "exploration_sigma", "bc_alpha", "critic_warmup_episodes", "imitation_rate",
)  # fmt: skip
"""The spec's fields and one that is not (refused as unknown)."""


@settings(max_examples=40, **FUZZ)
@given(
    fields=st.one_of(
        st.dictionaries(st.sampled_from(IMITATION_FIELDS), yaml_values, max_size=3), yaml_values
    )
)
def test_fuzzed_imitation_fields_build_a_spec_or_raise_one_value_error(fields):
    from sb3_uav.imitation import ImitationSpec

    try:
        spec = ImitationSpec.from_mapping(fields)
    except ValueError as error:
        assert "\n" not in str(error).strip()
        event(str(error)[:40])
    else:
        assert ImitationSpec.from_mapping(spec.to_dict()) == spec


message_flag = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.booleans(),
    st.sampled_from([0, 0.0, 1, 0.5, 3]),
)


@settings(max_examples=60, **FUZZ)
@given(
    loss=message_flag,
    delay=message_flag,
    noise=message_flag,
    num_uavs=st.integers(1, 4),
    observed_uavs=st.integers(0, 3),
)
def test_fuzzed_message_flags_give_a_channel_or_one_value_error(
    loss, delay, noise, num_uavs, observed_uavs
):
    import argparse

    from sb3_uav.cli_args import message_channel_from_args

    config = UAVAoIConfig(num_uavs=num_uavs, observed_uavs=observed_uavs, episode_length=10)
    args = argparse.Namespace(message_loss=loss, message_delay=delay, message_noise=noise)
    try:
        channel = message_channel_from_args(args, config)
    except ValueError as error:
        assert "\n" not in str(error).strip()
        event(str(error)[:40])
    else:
        if channel is not None:
            assert 0 <= channel.loss <= 1 and np.isfinite(channel.noise_std)
            assert 0 <= channel.delay_slots < config.episode_length
            assert num_uavs > 1 and observed_uavs > 0


@pytest.fixture(scope="module")
def recorded_model(tmp_path_factory) -> tuple[Path, dict[str, Any]]:
    """A small trained DDPG zip and its run record, as ``sb3-uav train`` writes them."""
    from sb3_uav.training.run import TrainingRun
    from sb3_uav.training.trainer import train

    folder = tmp_path_factory.mktemp("recorded")
    run = TrainingRun(
        algo="ddpg", config=UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5),
        env_steps=10, n_envs=1, hyperparams={"learning_starts": 10, "batch_size": 8},
        out=folder / "m", tensorboard_log=None, checkpoint_freq=None, eval_freq=0,
    )  # fmt: skip
    train(run, progress_bar=False)
    return run.model_path, yaml.safe_load(run.config_path.read_text())


RECORD_FIELDS = ("algo", "scenario", "hyperparams", "n_envs", "seed", "message_channel", "run_id")


@settings(max_examples=30, **FUZZ)
@given(field=st.sampled_from(RECORD_FIELDS), value=yaml_values)
def test_fuzzed_model_record_fields_load_or_raise_one_value_error(
    recorded_model, tmp_path_factory, field, value
):
    import shutil

    from sb3_uav.learners.model_files import load_model, trained_message_channel

    model_path, record = recorded_model
    folder = tmp_path_factory.mktemp("fuzzed")
    shutil.copy(model_path, folder / "m.zip")
    (folder / "m.yaml").write_text(yaml.safe_dump({**record, field: value}), encoding="utf-8")
    try:
        model, learner, _ = load_model(folder / "m.zip")
        trained_message_channel(folder / "m.zip")
    except ValueError as error:
        assert "\n" not in str(error).strip()
        event(f"{field}: {str(error)[:40]}")
    else:
        assert learner.name == "ddpg" and model.observation_space.shape is not None
