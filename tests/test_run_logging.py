"""The run configuration in TensorBoard: text and HPARAMS, written when training starts."""

from __future__ import annotations

from pathlib import Path

import yaml
from sb3_uav.envs import UAVAoIConfig
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData

from sb3_uav.learners.factory import make_model
from sb3_uav.training.run import TrainingRun
from sb3_uav.training.run_logging import CONFIG_TAG, RunConfigCallback, flatten_settings
from sb3_uav.training.trainer import train

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
FAST = {"learning_starts": 40, "batch_size": 32, "buffer_size": 1_000, "gradient_steps": 1}


def logged(log_dir: Path) -> tuple[dict[str, str], dict[str, str]]:
    """Text summaries (tag -> text) and the HPARAMS settings (name -> value as text)."""
    texts: dict[str, str] = {}
    hparams: dict[str, str] = {}
    for events in Path(log_dir).rglob("events.out.tfevents.*"):
        accumulator = EventAccumulator(str(events), size_guidance={"tensors": 0})
        accumulator.Reload()
        for tag in accumulator.Tags()["tensors"]:
            for event in accumulator.Tensors(tag):
                texts[tag] = event.tensor_proto.string_val[0].decode()
        content = accumulator.PluginTagToContent("hparams")
        start = HParamsPluginData.FromString(content["_hparams_/session_start_info"])
        for name, value in start.session_start_info.hparams.items():
            kind = value.WhichOneof("kind")
            hparams[name] = str(getattr(value, kind))
    return texts, hparams


def test_flatten_settings():
    flat = flatten_settings({"algo": "cadtc", "h": {"net": [1, 2], "lr": 0.1, "n": None}})
    assert flat == {"algo": "cadtc", "h/net": "[1, 2]", "h/lr": 0.1, "h/n": "None"}


def test_training_logs_its_resolved_configuration(tmp_path):
    run = TrainingRun(
        algo="ddpg",
        config=SMALL,
        env_steps=10,
        n_envs=1,
        hyperparams=FAST,
        out=tmp_path / "models" / "run",
        tensorboard_log=str(tmp_path / "runs"),
        checkpoint_freq=None,
        eval_freq=0,
    )
    train(run, progress_bar=False)
    texts, hparams = logged(tmp_path / "runs")
    text = texts[f"{CONFIG_TAG}/text_summary"]
    assert yaml.safe_load("\n".join(line[4:] for line in text.splitlines())) == run.to_dict()
    assert hparams["algo"] == "ddpg" and hparams["hyperparams/batch_size"] == "32.0"
    assert hparams["scenario/num_uavs"] == "2.0" and "scenario/aoi_weight" in hparams


def test_without_tensorboard_nothing_is_written(tmp_path):
    model = make_model("ddpg", config=SMALL, learning_starts=10, buffer_size=100)
    model.learn(10, callback=RunConfigCallback({"algo": "ddpg"}))
    assert not list(tmp_path.rglob("events.out.tfevents.*"))
