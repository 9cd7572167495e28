"""The import structure: no circle between modules or packages (function-level imports and
``TYPE_CHECKING`` imports included), layers one way (``envs`` <- ``sb3_uav`` <- ``tuning`` /
CLI), no source module over 600 lines, and no code under docs/ (its drivers live in
experiments/)."""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {
    "sb3_uav": ROOT / "sb3_uav",
    "sb3_uav.envs": ROOT / "envs",
    "sb3_uav.tuning": ROOT / "tuning",
}
MAX_LINES = 600
UNITS = (
    "envs",
    "tuning",
    "benchmark",
    "cadtc",
    "maddpg",
    "mappo",
    "vec_env",
    "scenarios",
    "training",
    "learners",
    "baselines",
    "analysis",
    "cli",
)
"""Subpackages of sb3_uav counted as one unit for the package-level circles."""


def modules() -> dict[str, Path]:
    found = {}
    for package, folder in SOURCES.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def imported(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The project modules ``module`` imports, anywhere in it (``from pkg import sub`` counts
    as importing ``pkg.sub`` when that is a module, else ``pkg``)."""
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = (
                    module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                )
                package = package[: len(package) - node.level + 1]
                base = ".".join([*package, *([node.module] if node.module else [])])
            names = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
            ]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                targets.add(name)
    return targets


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def unit(module: str) -> str | None:
    parts = module.split(".")
    if module == "sb3_uav":
        return None  # the package's lazy re-exports
    return ".".join(parts[:2]) if parts[1] in UNITS else module


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    known = modules()
    return {module: imported(module, path, known) for module, path in known.items()}


def test_no_module_imports_itself_back(graph):
    assert circles(graph) == []


def test_no_package_imports_itself_back(graph):
    packages: dict[str, set[str]] = {}
    for module, targets in graph.items():
        source = unit(module)
        if source is None:
            continue
        packages.setdefault(source, set()).update(
            target for target in map(unit, targets) if target not in (None, source)
        )
    assert circles(packages) == []


def test_the_layers_run_one_way(graph):
    for module, targets in graph.items():
        if module.startswith("sb3_uav.envs"):
            assert all(t.startswith("sb3_uav.envs") for t in targets), (module, targets)
        elif not module.startswith(("sb3_uav.tuning", "sb3_uav.benchmark", "sb3_uav.cli.commands")):
            # The core never reaches up into the tuning layer or the command line.
            assert not [t for t in targets if t.startswith("sb3_uav.tuning")], module


def test_the_circle_check_finds_a_circle():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("module", sorted(modules()))
def test_no_source_module_is_over_600_lines(module):
    lines = modules()[module].read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{module}: {lines} lines"


def test_docs_hold_no_code():
    """docs/ keeps text, figures and data: a driver of its data goes to experiments/ (linted,
    type-checked and smoke-run: tests/test_experiments.py), or its rerun is written as
    `sb3-uav` commands in the docs. The files git tracks there (every file, outside a git
    checkout)."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--", "docs"], cwd=ROOT, capture_output=True, text=True
    )
    if listed.returncode == 0:
        paths = [path for path in listed.stdout.split("\0") if path]
    else:
        paths = [path.relative_to(ROOT).as_posix() for path in (ROOT / "docs").rglob("*")]
    assert paths, "no docs/ found"
    assert [path for path in paths if path.endswith((".py", ".sh"))] == []


def _train_path_script():
    """perf/train_path.py, imported from its file (perf/ is scripts, not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("train_path", ROOT / "perf" / "train_path.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_the_path_tracer_counts_a_move_per_hand_off_between_modules():
    script = _train_path_script()
    tracer = script.PathTracer()
    # Three calls: two in sb3_uav.files in a row (one stay), then one in sb3_uav.noise.
    for module, function in (
        ("sb3_uav.files", "a"),
        ("sb3_uav.files", "b"),
        ("numpy", "c"),
        ("sb3_uav.noise", "d"),
    ):
        frame = type("Frame", (), {})()
        frame.f_globals = {"__name__": module}
        frame.f_code = type("Code", (), {"co_name": function})()
        tracer(frame, "call", None)
    assert tracer.moves() == ["sb3_uav.files: a b", "sb3_uav.noise: d"]


def test_the_path_from_train_to_learn_stays_short(tmp_path, monkeypatch):
    """Issue 32, point 9: 79 moves at 0c91005, 44 after (``python perf/train_path.py --base
    0c91005``); a change that lengthens the path past these bounds says so here."""
    monkeypatch.chdir(tmp_path)
    paths = _train_path_script().count_this_tree()
    assert len(paths["fresh"]) - 1 <= 45, "\n".join(paths["fresh"])
    assert len(paths["resume"]) - 1 <= 92, "\n".join(paths["resume"])
