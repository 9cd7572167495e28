"""Export a study's top trials for the full budget and print the commands that retrain them.

The trials of ``experiments/tuning_studies.sh`` train 2,000 episodes (the budget, scenario,
env copies and evaluation layouts are read from the study's setup); their exploration noise
decays over ``noise_decay_episodes`` of them. At 12,000 episodes the same fraction of training
is exploration, so each export scales ``action_noise.decay_episodes`` by the budgets' ratio
(as the defaults' 8,000 of 12,000 are 1,333 of 2,000). Writes ``OUT/<study>_trialN.yaml``
(the format ``sb3-uav train --hyperparams`` reads) and prints one ``sb3-uav train`` command
per line: the top ``--top`` trials at seed 0, and the best one also at ``--extra-seeds``.

    python experiments/tuning_retrain.py \\
        --storage journal:///$PWD/runs/tuning/studies.log \\
        --study cadtc-tuned --top 5 --out runs/tuning/retrain > jobs.txt
"""

from __future__ import annotations

import argparse
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import optuna
import yaml
from sb3_uav.envs import UAVAoIConfig
from sb3_uav.tuning.storage import make_storage
from sb3_uav.tuning.study import SETUP_ATTR, scenario_arguments

from sb3_uav.cli_args import timesteps_per_env_step

FULL_EPISODES = 12_000


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--storage", required=True)
    parser.add_argument("--study", required=True)
    parser.add_argument("--top", type=int, default=5)
    parser.add_argument("--extra-seeds", type=int, nargs="*", default=[1, 2])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    study = optuna.load_study(study_name=args.study, storage=make_storage(args.storage))
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    ranked = sorted(complete, key=lambda trial: cast(float, trial.value), reverse=True)[: args.top]
    setup = study.user_attrs[SETUP_ATTR]
    algo = setup["algo"]
    config = UAVAoIConfig.from_dict(setup["scenario"])
    env_steps = setup["timesteps"] // timesteps_per_env_step(algo, config)
    trial_episodes = env_steps // config.episode_length
    args.out.mkdir(parents=True, exist_ok=True)
    for rank, trial in enumerate(ranked):
        hyperparams = trial.user_attrs["hyperparams"]
        noise = hyperparams["action_noise"]
        noise["decay_episodes"] = round(noise["decay_episodes"] * FULL_EPISODES / trial_episodes)
        path = args.out / f"{args.study}_trial{trial.number}.yaml"
        header = (
            f"# {args.study} trial {trial.number} (rank {rank + 1} of {len(complete)} complete): "
            f"validation return {trial.value:.2f} at {trial_episodes} episodes; noise decay "
            f"scaled x{FULL_EPISODES // trial_episodes} for {FULL_EPISODES} episodes\n"
        )
        path.write_text(header + yaml.safe_dump(hyperparams, sort_keys=False))
        seeds = [0] + (args.extra_seeds if rank == 0 else [])
        for seed in seeds:
            out = args.out / f"{algo}_trial{trial.number}_seed{seed}"
            command = [
                "sb3-uav", "train", "--algo", algo, *scenario_arguments(setup["scenario"]),
                "--n-envs", str(setup["n_envs"]), "--seed", str(seed),
                "--env-steps", str(FULL_EPISODES * config.episode_length),
                "--hyperparams", str(path), "--eval-seed", str(setup.get("eval_seed", 0)),
                "--eval-episodes", str(setup["eval_episodes"]), "--eval-freq", "25000",
                "--checkpoint-freq", "50000", "--no-progress", "--out", str(out),
            ]  # fmt: skip
            print(shlex.join(command))


if __name__ == "__main__":
    main()
