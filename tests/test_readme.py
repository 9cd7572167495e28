"""The README's Python code blocks run as written, and the model one saves evaluates with
`sb3-uav evaluate --model` (no run configuration beside it)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)


def python_blocks() -> list[str]:
    return BLOCK.findall(README.read_text(encoding="utf-8"))


def run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_readme_has_python_blocks_that_compile():
    blocks = python_blocks()
    assert len(blocks) >= 4
    for number, block in enumerate(blocks):
        compile(block, f"README.md python block {number}", "exec")
    assert any("make_model(" in block for block in blocks)


@pytest.mark.slow
def test_the_readme_python_blocks_run_as_written(tmp_path):
    # Each block in a fresh interpreter (a reader pastes one at a time), in an empty folder.
    for number, block in enumerate(python_blocks()):
        script = tmp_path / f"block{number}.py"
        script.write_text(block, encoding="utf-8")
        done = run([sys.executable, str(script)], cwd=tmp_path)
        assert done.returncode == 0, f"README python block {number}:\n{block}\n{done.stderr}"
    # The CADTC block saves its model from plain Python; the CLI evaluates it as it is.
    assert (tmp_path / "cadtc.zip").exists()
    done = run(
        [sys.executable, "-m", "sb3_uav.cli.commands", "evaluate", "--model", "cadtc.zip",
         "--episodes", "3", "--no-progress"],
        cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "learner cadtc read from the zip" in done.stdout
    assert "N=5 UAVs, K=10 SNs" in done.stdout
