"""The resolved run configuration in TensorBoard, so that runs can be told apart there.

:class:`RunConfigCallback` writes, when training starts, the configuration as text
(``config/run``: the YAML ``sb3-uav train`` writes beside the model) and as hyperparameters
(TensorBoard's HPARAMS tab: one column per scalar setting, e.g. ``algo``, ``seed``,
``scenario/aoi_weight``, ``hyperparams/batch_size``), straight to the TensorBoard writer of the
model's logger. Without TensorBoard (no ``tensorboard_log``) it does nothing.

:class:`EnvStepAxis` puts every TensorBoard tag of a run on the console's axis, env steps
(SB3's own ``time/total_timesteps`` keeps its count of timesteps): "eval at 1,000 env steps"
is plotted at 1,000, whatever the learner's SB3 timesteps per env step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import HParam, TensorBoardOutputFormat

CONFIG_TAG = "config/run"
"""TensorBoard text tag of the run configuration."""

HPARAMS_TAG = "hparams"

HPARAM_METRICS = ("eval/episode_return", "eval/mean_aoi", "rollout/ep_rew_mean")
"""Scalar tags the HPARAMS tab shows beside each run's settings (logged by the training)."""


def flatten_settings(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``values`` as one level of ``"a/b"`` keys with TensorBoard hparam values: numbers,
    bools and strings as they are, anything else (lists, None) as its text.

    :param values: a nested mapping (the run configuration).
    :param prefix: prepended to every key.
    """
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_settings(value, prefix=f"{name}/"))
        elif isinstance(value, bool | int | float | str):
            flat[name] = value
        else:
            flat[name] = str(value)
    return flat


class EnvStepTensorBoard(TensorBoardOutputFormat):
    """The TensorBoard output of a model's logger with its steps in env steps: SB3 dumps at
    its timesteps, ``timesteps_per_env_step`` of them per env step (N for the per-agent
    learners, 1 for maddpg/matd3).

    :param inner: the logger's TensorBoard output, whose writer this one writes with.
    :param timesteps_per_env_step: SB3 timesteps per env step.
    """

    def __init__(self, inner: TensorBoardOutputFormat, timesteps_per_env_step: int) -> None:
        # The inner output's writer and state: no second event file.
        self.writer = inner.writer
        self._is_closed = inner._is_closed
        self.timesteps_per_env_step = timesteps_per_env_step

    def write(
        self,
        key_values: dict[str, Any],
        key_excluded: dict[str, tuple[str, ...]],
        step: int = 0,
    ) -> None:
        super().write(key_values, key_excluded, step // self.timesteps_per_env_step)


class EnvStepAxis(BaseCallback):
    """Puts the model's TensorBoard output on env steps (:class:`EnvStepTensorBoard`) when
    training starts; first in the callback list, so every later writer uses it.

    :param timesteps_per_env_step: SB3 timesteps per env step.
    """

    def __init__(self, timesteps_per_env_step: int) -> None:
        super().__init__()
        self.timesteps_per_env_step = timesteps_per_env_step

    def _on_training_start(self) -> None:
        formats = self.model.logger.output_formats
        for index, output in enumerate(formats):
            if isinstance(output, TensorBoardOutputFormat) and not isinstance(
                output, EnvStepTensorBoard
            ):
                formats[index] = EnvStepTensorBoard(output, self.timesteps_per_env_step)

    def _on_step(self) -> bool:
        return True


class RunConfigCallback(BaseCallback):
    """Writes ``run_config`` to TensorBoard at the start of training (text and HPARAMS).

    :param run_config: the resolved run configuration (``TrainingRun.to_dict()``), YAML data.
    """

    def __init__(self, run_config: Mapping[str, Any]) -> None:
        super().__init__()
        self.run_config = dict(run_config)

    def _on_training_start(self) -> None:
        writers = [
            output
            for output in self.model.logger.output_formats
            if isinstance(output, TensorBoardOutputFormat)
        ]
        if not writers:
            return
        text = yaml.safe_dump(self.run_config, sort_keys=False)
        # TensorBoard renders text as markdown: indented lines stay verbatim (a code block).
        values = {
            CONFIG_TAG: "\n".join(f"    {line}" for line in text.splitlines()),
            HPARAMS_TAG: HParam(
                flatten_settings(self.run_config), dict.fromkeys(HPARAM_METRICS, 0.0)
            ),
        }
        for writer in writers:
            # Written now rather than at the logger's next dump, which a short run may not reach.
            writer.write(values, dict.fromkeys(values, ()), step=self.model.num_timesteps)

    def _on_step(self) -> bool:
        return True
