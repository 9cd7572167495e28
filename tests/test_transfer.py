"""sb3-uav transfer: the grid and its density line, the CSV and figures, bad input, the
transfer notices, and the refusal of a model that cannot read a grid point."""

from __future__ import annotations

import csv
import math

import pytest
import yaml
from sb3_uav.envs import UAVAoIConfig

from sb3_uav.analysis.transfer import (
    COLUMNS,
    area_sides,
    parse_area_scale,
    parse_counts,
    transfer_points,
)
from sb3_uav.cli import commands as cli

SMALL = UAVAoIConfig(num_uavs=2, num_sensors=3, episode_length=5)
GRID = ["--num-uavs", "2,3", "--num-sensors", "3,6"]


def test_counts_area_scale_and_points():
    assert parse_counts("8, 3,5,3", "--num-uavs") == (3, 5, 8)
    for text, message in (("", "at least one"), (" , ", "at least one"), ("3,x", "'x' is not")):
        with pytest.raises(ValueError, match=message):
            parse_counts(text, "--num-uavs")
    with pytest.raises(ValueError, match="must be >= 1, got 0"):
        parse_counts("0,2", "--num-uavs")
    assert parse_area_scale(None, "2,3") == "none"
    assert parse_area_scale("1, 1.5", "2,3") == {2: 1.0, 3: 1.5}
    # The factors follow the order --num-uavs gives, not the sorted grid.
    assert parse_area_scale("2,1", "8,3") == {8: 2.0, 3: 1.0}
    with pytest.raises(ValueError, match="3 factors for 2 team sizes"):
        parse_area_scale("1,2,3", "2,3")
    with pytest.raises(ValueError, match="names a team size twice"):
        parse_area_scale("1,2", "3,3")
    with pytest.raises(ValueError, match="> 0"):
        parse_area_scale("1,-2", "2,3")
    with pytest.raises(ValueError, match="none, sqrt or"):
        parse_area_scale("square", "2,3")
    base = UAVAoIConfig()  # 200 m, N = 5
    assert area_sides(base, (5, 8)) == {5: 200.0, 8: 200.0}
    sides = area_sides(base, (5, 20), "sqrt")
    assert sides[5] == 200.0 and math.isclose(sides[20], 400.0)
    assert area_sides(base, (5, 8), {5: 1.0, 8: 2.0}) == {5: 200.0, 8: 400.0}
    # The grid, and the density line K = round(2 N) through it.
    assert transfer_points((2, 3), (4, 10), 2.0) == [
        (2, 4, True, True),
        (2, 10, True, False),
        (3, 4, True, False),
        (3, 6, False, True),
        (3, 10, True, False),
    ]


@pytest.fixture
def ddpg_zip(tmp_path):
    """An untrained DDPG model with its run configuration (trained scenario: SMALL)."""
    from sb3_uav.learners.factory import make_model
    from sb3_uav.training.run import TrainingRun

    path = tmp_path / "ddpg_small.zip"
    make_model("ddpg", config=SMALL, buffer_size=500).save(path)
    run = TrainingRun(algo="ddpg", config=SMALL, out=path.with_suffix(""))
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    return path


def transfer(tmp_path, *extra):
    out = tmp_path / "out"
    code = cli.main(
        ["transfer", *GRID, "--episodes", "2", "--no-progress", "--out", str(out), *extra]
    )
    assert code == 0
    return out


def usage_error(capsys, *argv):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["transfer", "--out", "unused", "--no-progress", *argv])
    assert exit_info.value.code == 2
    return capsys.readouterr().err


@pytest.mark.slow
def test_transfer_writes_the_table_and_figures(tmp_path, capsys, ddpg_zip):
    out = transfer(tmp_path, "--model", str(ddpg_zip), "--heuristics", "auction")
    printed = capsys.readouterr().out
    assert "note: model ddpg_small (ddpg): trained with N=2, K=3: 4 of its 5 points" in printed
    with open(out / "transfer.csv", newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames) == COLUMNS
        rows = list(reader)
    # The grid {2, 3} x {3, 6} and the density line K = round(1.5 N): (3, 4) added.
    points = [(int(r["num_uavs"]), int(r["num_sensors"])) for r in rows]
    assert points == [(2, 3), (2, 6), (3, 3), (3, 4), (3, 6)] * 2
    model = [r for r in rows if r["method"] == "ddpg_small"]
    assert [r["transfer"] for r in model] == ["0", "1", "1", "1", "1"]
    assert {r["kind"] for r in model} == {"model"} and model[0]["trained_num_sensors"] == "3"
    auction = [r for r in rows if r["method"] == "auction"]
    assert {r["kind"] for r in auction} == {"heuristic"} and auction[0]["transfer"] == "nan"
    assert [r["on_density_line"] for r in auction] == ["1", "0", "0", "1", "0"]
    assert [r["in_grid"] for r in auction] == ["1", "1", "1", "0", "1"]
    assert {r["episodes"] for r in rows} == {"2"} and {r["area_size_m"] for r in rows} == {"200.0"}
    for row in rows:
        assert math.isfinite(float(row["mean_aoi"])) and float(row["mean_aoi_ci95"]) >= 0
    table = (out / "table.md").read_text(encoding="utf-8")
    assert table.count("\n") == 2 + len(rows) and "| ddpg_small | 2, 3 | 3 | 6 |" in table
    for name in ("heatmap_ddpg_small.png", "heatmap_auction.png", "aoi_vs_uavs.png"):
        assert (out / name).stat().st_size > 0


def test_transfer_scales_the_area(tmp_path):
    out = transfer(tmp_path, "--heuristics", "greedy", "--area-scale", "sqrt")
    with open(out / "transfer.csv", newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames) == COLUMNS
        rows = list(reader)
    # The grid and the density line K = round(2 N) of the defaults (N = 5, K = 10): (2, 4).
    assert len(rows) == 5 and {r["method"] for r in rows} == {"greedy"}
    sides = {int(r["num_uavs"]): float(r["area_size_m"]) for r in rows}
    # No model: the defaults, N0 = 5 UAVs on 200 m.
    assert math.isclose(sides[2], 200 * math.sqrt(2 / 5))
    assert math.isclose(sides[3], 200 * math.sqrt(3 / 5))
    for name in ("heatmap_greedy.png", "aoi_vs_uavs.png", "table.md"):
        assert (out / name).stat().st_size > 0


def test_transfer_refuses_bad_input(tmp_path, capsys):
    assert "give at least one count" in usage_error(capsys, "--num-uavs", "")
    assert "every count must be >= 1, got 0" in usage_error(capsys, "--num-uavs", "0,3")
    assert "'many' is not an integer" in usage_error(capsys, "--num-sensors", "many")
    assert "unknown ['oracle']" in usage_error(capsys, "--heuristics", "auction,oracle")
    assert "nothing to evaluate" in usage_error(capsys, "--heuristics", "none")
    assert "2 factors for 3 team sizes" in usage_error(
        capsys, "--num-uavs", "2,3,5", "--area-scale", "1,2"
    )
    missing = tmp_path / "missing.zip"
    assert f"--model {missing}: cannot load it" in usage_error(capsys, "--model", str(missing))
    broken = tmp_path / "broken.zip"
    broken.write_bytes(b"not a zip")
    assert f"--model {broken}: cannot load it" in usage_error(capsys, "--model", str(broken))


def test_transfer_refuses_a_model_that_cannot_read_the_grid(capsys, ddpg_zip):
    err = usage_error(capsys, "--model", str(ddpg_zip), *GRID, "--set", "observed_sensors=3")
    assert "model ddpg_small (ddpg) cannot be evaluated at N=2, K=3" in err
    assert "trained with observed_sensors=2 (here 3)" in err


def test_evaluate_notices_a_transfer_of_a_cadtc_model(tmp_path, capsys):
    from sb3_uav.learners.factory import make_model
    from sb3_uav.training.run import TrainingRun

    path = tmp_path / "cadtc.zip"
    make_model("cadtc", config=SMALL, buffer_size=500).save(path)
    run = TrainingRun(algo="cadtc", config=SMALL, out=path.with_suffix(""))
    run.config_path.write_text(yaml.safe_dump(run.to_dict(), sort_keys=False))
    argv = ["evaluate", "--model", str(path), "--episodes", "2", "--no-progress"]
    assert cli.main([*argv, "--set", "num_uavs=3", "--set", "num_sensors=6"]) == 0
    out = capsys.readouterr().out
    assert "note: transfer evaluation: the model was trained with N=2 UAVs, K=3 sensors" in out
    assert "N=3 UAVs, K=6 SNs" in out
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*argv, "--set", "num_uavs=3", "--set", "observed_uavs=1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "a CADTC policy reads the joint view" in err and "observed_uavs=2 (here 1)" in err


def test_area_factors_follow_the_order_given_and_added_points_are_named(tmp_path, capsys):
    from sb3_uav.cli import commands as cli

    argv = [
        "transfer", "--heuristics", "greedy", "--num-uavs", "8,3", "--num-sensors", "6",
        "--area-scale", "2,1", "--episodes", "1", "--no-progress", "--out", str(tmp_path),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    with open(tmp_path / "transfer.csv", newline="") as handle:
        sides = {int(r["num_uavs"]): float(r["area_size_m"]) for r in csv.DictReader(handle)}
    assert sides == {3: 200.0, 8: 400.0}
    assert "lie on the density line (K = round(2 N), --sensors-per-uav): N=8, K=16" in (
        capsys.readouterr().out
    )
