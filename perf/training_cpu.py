"""CPU-seconds of a short tuned CADTC and DDPG training, baseline commit against this tree.

Each learner trains with ``sb3_uav.training.trainer.train`` as ``sb3-uav train`` does: its tuned
hyperparameters (``--hyperparams tuned``), 32 env copies, difference rewards, seed 0, from
scratch for ``--episodes`` episodes (whole rollouts of 32 episodes), with one held-out
evaluation of 50 validation layouts at the end and no checkpoints. Every run is a fresh
subprocess at one thread (``OMP_NUM_THREADS=1``, ``torch.set_num_threads(1)``) that imports
``sb3_uav`` from one tree: the baseline commit's (a git worktree, ``--base``) or this one's.
The two alternate ``--rounds`` times; the table gives each one's process CPU-seconds
(``time.process_time``: not wall time, which the other work on a shared machine stretches)
of the ``train`` call, their median and the ratio baseline / this tree. torch's one-time
import of ``torch._dynamo`` (about 3 CPU-s, at the first optimizer) is paid before timing.

The per-part profile comes from the same runs: methods of the model, its networks,
optimizers, replay buffer and env are wrapped with CPU timers (a few microseconds per
gradient step), so it holds for the baseline's stock SB3 code and this tree's alike:

- collection: env step, the actor's inference (``predict``), exploration noise and action
  scaling, adding to the replay buffer, the callbacks and SB3's loop;
- each gradient step: replay sampling, the target (target actor, target critic), the
  critic's forward, backward and Adam step, the actor's forward, its critic forward, its
  backward and Adam step, the target networks' Polyak update, logging, the rest of ``train``
  (losses, target noise, zeroing gradients);
- the held-out evaluation, and the rest of the run (model build, SB3's loop, log dumps).

``--levers`` also runs ``perf/training_levers.py`` on this tree: each lever's gain and the
matrix products' floor of a gradient step.

Run: ``python perf/training_cpu.py [--episodes 192] [--rounds 3] [--learners cadtc ddpg]
[--levers] [--json out.json]`` (the baseline worktree is made at ``--base-tree`` with
``git worktree add`` when missing).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
TREE = HERE.parents[1]
BASE_COMMIT = "0c91005"
EPISODE_LENGTH = 25
COPIES = 32
EVAL_EPISODES = 50

PARTS = (
    ("collection", "env step"),
    ("collection", "inference (predict)"),
    ("collection", "noise and action scaling"),
    ("collection", "replay buffer add"),
    ("collection", "callbacks and SB3 loop"),
    ("gradient steps", "replay sampling"),
    ("gradient steps", "target: actor"),
    ("gradient steps", "target: critic"),
    ("gradient steps", "critic forward"),
    ("gradient steps", "critic backward"),
    ("gradient steps", "critic Adam step"),
    ("gradient steps", "actor forward"),
    ("gradient steps", "actor: critic forward"),
    ("gradient steps", "actor backward"),
    ("gradient steps", "actor Adam step"),
    ("gradient steps", "target (Polyak) updates"),
    ("gradient steps", "logging"),
    ("gradient steps", "rest (losses, zero_grad)"),
    ("other", "evaluation (50 layouts)"),
    ("other", "model build, SB3 loop, log dumps"),
)


def single_thread_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    return env


def import_tree(tree: Path) -> Any:
    """Import ``sb3_uav`` (and its ``envs`` and ``tuning``) from ``tree``, checked."""
    # The editable install's finder would serve a module the tree lacks from this checkout.
    sys.meta_path[:] = [
        finder
        for finder in sys.meta_path
        if not getattr(finder, "__module__", "").startswith("__editable__")
    ]
    sys.path.insert(0, str(tree))
    import sb3_uav

    # The installed package maps sb3_uav.envs to this checkout's envs/: the tree's own first.
    sb3_uav.__path__.append(str(tree))
    import sb3_uav.envs

    import sb3_uav.learners.factory

    check_tree(tree)
    return sb3_uav


def check_tree(tree: Path) -> None:
    """RuntimeError unless every imported ``sb3_uav`` module comes from ``tree``."""
    for name, module in list(sys.modules.items()):
        if name == "sb3_uav" or name.startswith("sb3_uav."):
            path = Path(str(getattr(module, "__file__", None) or tree)).resolve()
            if tree.resolve() not in (path, *path.parents):
                raise RuntimeError(f"{name} comes from {path}, not from {tree}")


class Parts:
    """Exclusive CPU-seconds per part, from timers wrapped around methods."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.in_train = False
        self.backward_part = "critic backward"

    def timed(
        self, function: Callable[..., Any], part: str, when: Callable[[], bool] | None = None
    ) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if when is not None and not when():
                return function(*args, **kwargs)
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[part] += time.process_time() - start

        return wrapper

    def wrap(self, owner: Any, name: str, part: str, in_train: bool | None = None) -> None:
        when = None if in_train is None else (lambda: self.in_train == in_train)
        setattr(owner, name, self.timed(getattr(owner, name), part, when))

    def instrument(self, model: Any) -> None:
        """Wrap the model's parts (once it is built). The model's own methods are wrapped on
        its class: an instance attribute would be pickled into every saved model."""
        import torch as th

        algorithm = type(model)
        train = algorithm.train

        def timed_train(obj: Any, *args: Any, **kwargs: Any) -> Any:
            if not getattr(obj.logger, "_timed", False):
                self.wrap(obj.logger, "record", "logging", in_train=True)
                obj.logger._timed = True
            self.in_train = True
            start = time.process_time()
            try:
                return train(obj, *args, **kwargs)
            finally:
                self.seconds["train"] += time.process_time() - start
                self.in_train = False

        algorithm.train = timed_train
        for name, part in (
            ("learn", "learn"),
            ("collect_rollouts", "collect"),
            ("_sample_action", "sample action"),
        ):
            method = getattr(algorithm, name)
            setattr(algorithm, name, self.timed(method, part))
        self.wrap(model.policy, "predict", "inference (predict)")
        self.wrap(model.env, "step", "env step")
        self.wrap(model.replay_buffer, "add", "replay buffer add")
        self.wrap(model.replay_buffer, "sample", "replay sampling")
        self.wrap(model.actor_target, "forward", "target: actor")
        self.wrap(model.critic_target, "forward", "target: critic")
        self.wrap(model.actor, "forward", "actor forward", in_train=True)

        def critic_part(name: str, part: str, backward: str) -> None:
            function = getattr(model.critic, name)

            def forward(*args: Any, **kwargs: Any) -> Any:
                self.backward_part = backward
                return function(*args, **kwargs)

            setattr(model.critic, name, self.timed(forward, part))

        critic_part("forward", "critic forward", "critic backward")
        critic_part("q1_forward", "actor: critic forward", "actor backward")
        self.wrap(model.critic.optimizer, "step", "critic Adam step")
        self.wrap(model.actor.optimizer, "step", "actor Adam step")
        backward = th.Tensor.backward

        def timed_backward(tensor: Any, *args: Any, **kwargs: Any) -> Any:
            if not self.in_train:
                return backward(tensor, *args, **kwargs)
            start = time.process_time()
            try:
                return backward(tensor, *args, **kwargs)
            finally:
                self.seconds[self.backward_part] += time.process_time() - start

        th.Tensor.backward = timed_backward  # type: ignore[method-assign]
        # SB3's Polyak update, and this tree's fast path (by module global, as it calls them).
        import stable_baselines3.td3.td3 as td3

        self.wrap(td3, "polyak_update", "target (Polyak) updates")
        with contextlib.suppress(ImportError):
            import sb3_uav.learners.fast_updates as fast

            self.wrap(fast, "sample_replay", "replay sampling")
            adam_step = fast.adam_step

            def timed_adam(optimizer: Any) -> None:
                part = "actor" if optimizer is model.actor.optimizer else "critic"
                self.timed(adam_step, f"{part} Adam step")(optimizer)

            fast.adam_step = timed_adam
            self.wrap(fast, "foreach_polyak", "target (Polyak) updates")
            self.wrap(fast, "polyak_update", "target (Polyak) updates")

    def exclusive(self, total: float) -> dict[str, float]:
        """The parts of :data:`PARTS`, each without the parts inside it."""
        s = self.seconds
        in_train = [part for group, part in PARTS if group == "gradient steps"]
        measured = {part: s.get(part, 0.0) for part in in_train}
        measured["rest (losses, zero_grad)"] = s["train"] - sum(
            value for part, value in measured.items() if part != "rest (losses, zero_grad)"
        )
        evaluation = s.get("evaluation (50 layouts)", 0.0)
        collect_parts = s["env step"] + s["sample action"] + s["replay buffer add"]
        result = {
            "env step": s["env step"],
            "inference (predict)": s["inference (predict)"],
            "noise and action scaling": s["sample action"] - s["inference (predict)"],
            "replay buffer add": s["replay buffer add"],
            # The held-out evaluation runs in a callback of the collection loop.
            "callbacks and SB3 loop": s["collect"] - collect_parts - evaluation,
            **measured,
            "evaluation (50 layouts)": evaluation,
        }
        result["model build, SB3 loop, log dumps"] = total - sum(result.values())
        return result


def worker(tree: Path, algo: str, episodes: int, out: Path) -> None:
    """One timed training run of ``algo`` with ``tree``'s sb3_uav; figures to ``out``."""
    import torch as th

    th.set_num_threads(1)
    import_tree(tree)
    from sb3_uav.envs import UAVAoIConfig

    import sb3_uav.training.callbacks as callbacks
    import sb3_uav.training.trainer as training
    from sb3_uav.learners.registry import load_hyperparams
    from sb3_uav.training.run import TrainingRun

    # torch imports torch._dynamo at the first optimizer, once per process: not timed.
    th.optim.Adam([th.zeros(1, requires_grad=True)])
    parts = Parts()
    build = training.build_model
    models: list[Any] = []

    def instrumented_build(*args: Any, **kwargs: Any) -> Any:
        model = build(*args, **kwargs)
        parts.instrument(model)
        models.append(model)
        return model

    training.build_model = instrumented_build
    parts.wrap(callbacks, "evaluate_on_heldout", "evaluation (50 layouts)")
    env_steps = episodes * EPISODE_LENGTH
    with tempfile.TemporaryDirectory() as folder:
        run = TrainingRun(
            algo=algo,
            config=UAVAoIConfig(reward_mode="difference"),
            env_steps=env_steps,
            seed=0,
            n_envs=COPIES,
            hyperparams=load_hyperparams("tuned", algo),
            out=Path(folder) / "run",
            checkpoint_freq=None,
            eval_freq=env_steps,
            eval_episodes=EVAL_EPISODES,
        )
        start = time.process_time()
        training.train(run, progress_bar=False)
        total = time.process_time() - start
    (model,) = models
    check_tree(tree)
    figures = {
        "tree": str(tree),
        "algo": algo,
        "episodes": int(model.num_timesteps // model.env.num_envs * COPIES // EPISODE_LENGTH),
        "gradient_steps": int(model._n_updates),
        "torch_threads": th.get_num_threads(),
        "cpu_seconds": total,
        "parts": parts.exclusive(total),
    }
    out.write_text(json.dumps(figures), encoding="utf-8")


def base_tree(path: Path, commit: str) -> Path:
    """The baseline worktree at ``path``, made with ``git worktree add`` when missing."""
    if not path.exists():
        subprocess.run(
            ["git", "-C", str(TREE), "worktree", "add", "--detach", str(path), commit],
            check=True,
            capture_output=True,
        )
    head = subprocess.run(
        ["git", "-C", str(path), "rev-parse", "HEAD"], check=True, capture_output=True, text=True
    ).stdout.strip()
    wanted = subprocess.run(
        ["git", "-C", str(TREE), "rev-parse", commit], check=True, capture_output=True, text=True
    ).stdout.strip()
    if head != wanted:
        raise SystemExit(f"{path} is at {head[:7]}, not at {commit}")
    return path


def run_worker(tree: Path, algo: str, episodes: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "figures.json"
        command = [sys.executable, str(HERE), "--worker", str(tree), "--algo", algo]
        command += ["--episodes", str(episodes), "--worker-out", str(out)]
        subprocess.run(command, check=True, env=single_thread_env(), cwd=folder)
        return json.loads(out.read_text(encoding="utf-8"))


def median_parts(runs: list[dict[str, Any]]) -> dict[str, float]:
    return {part: statistics.median(run["parts"][part] for run in runs) for _, part in PARTS}


def print_comparison(algo: str, base: list[dict[str, Any]], new: list[dict[str, Any]]) -> None:
    base_cpu = statistics.median(run["cpu_seconds"] for run in base)
    new_cpu = statistics.median(run["cpu_seconds"] for run in new)
    base_runs = ", ".join(f"{run['cpu_seconds']:.1f}" for run in base)
    new_runs = ", ".join(f"{run['cpu_seconds']:.1f}" for run in new)
    print(
        f"\n{algo}: {base[0]['episodes']} episodes, {base[0]['gradient_steps']} gradient steps, "
        f"{base[0]['torch_threads']} torch thread; CPU-s per run: baseline {base_runs}; "
        f"this tree {new_runs}"
    )
    base_parts, new_parts = median_parts(base), median_parts(new)
    print(f"{'part':<45}{'baseline s':>11}{'share':>7}{'this tree s':>12}{'share':>7}{'ratio':>7}")
    for group, part in PARTS:
        old, now = base_parts[part], new_parts[part]
        ratio = f"{old / now:7.2f}" if now > 1e-3 else "      -"
        print(
            f"{group + ': ' + part:<45}{old:>11.2f}{old / base_cpu:>7.1%}"
            f"{now:>12.2f}{now / new_cpu:>7.1%}{ratio}"
        )
    print(f"{'total (median run)':<45}{base_cpu:>11.2f}{'':>7}{new_cpu:>12.2f}{'':>7}", end="")
    print(f"{base_cpu / new_cpu:7.2f}")
    rounds = [old["cpu_seconds"] / now["cpu_seconds"] for old, now in zip(base, new, strict=True)]
    base_sum, new_sum = (sum(run["cpu_seconds"] for run in runs) for runs in (base, new))
    print(
        f"ratio baseline / this tree: {base_cpu / new_cpu:.2f} of the medians, "
        f"{base_sum / new_sum:.2f} of the sums over rounds; per round "
        + ", ".join(f"{ratio:.2f}" for ratio in rounds)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=192, help="episodes per run")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each tree, alternating")
    parser.add_argument("--learners", nargs="+", default=["cadtc", "ddpg"])
    parser.add_argument("--base", default=BASE_COMMIT, help="baseline commit")
    parser.add_argument("--base-tree", type=Path, help="its worktree (default: made in /tmp)")
    parser.add_argument(
        "--levers", action="store_true", help="also run perf/training_levers.py (this tree)"
    )
    parser.add_argument("--lever-rounds", type=int, default=15)
    parser.add_argument("--lever-steps", type=int, default=8, help="gradient steps per timing")
    parser.add_argument("--no-compare", action="store_true", help="only --levers")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--algo", help=argparse.SUPPRESS)
    parser.add_argument("--worker-out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        worker(args.worker, args.algo, args.episodes, args.worker_out)
        return

    figures: dict[str, Any] = {"base_commit": args.base, "episodes": args.episodes}
    if not args.no_compare:
        base = base_tree(
            args.base_tree or Path(tempfile.gettempdir()) / f"sb3-uav-base-{args.base}", args.base
        )
        figures["base_tree"] = str(base)
        for algo in args.learners:
            runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "this tree": []}
            for _ in range(args.rounds):
                runs["baseline"].append(run_worker(base, algo, args.episodes))
                runs["this tree"].append(run_worker(TREE, algo, args.episodes))
            print_comparison(algo, runs["baseline"], runs["this tree"])
            base_cpu = statistics.median(run["cpu_seconds"] for run in runs["baseline"])
            new_cpu = statistics.median(run["cpu_seconds"] for run in runs["this tree"])
            base_sum = sum(run["cpu_seconds"] for run in runs["baseline"])
            new_sum = sum(run["cpu_seconds"] for run in runs["this tree"])
            figures[algo] = {
                **runs,
                "ratio": base_cpu / new_cpu,
                "ratio_of_sums": base_sum / new_sum,
            }
    if args.levers:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "levers.json"
            script = HERE.with_name("training_levers.py")
            command = [sys.executable, str(script), "--json", str(out)]
            command += ["--learners", *args.learners, "--rounds", str(args.lever_rounds)]
            command += ["--steps", str(args.lever_steps)]
            subprocess.run(command, check=True, env=single_thread_env())
            for algo, levers in json.loads(out.read_text(encoding="utf-8")).items():
                figures.setdefault(algo, {})["levers"] = levers
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
