"""Packaging: every third-party import is a declared requirement of sb3-uav, the optional parts
(the ``tuning`` extra) stay optional, the CLI starts without its heavy modules, CI installs
through the README's commands, and the tracked model zips stay within 25 MB."""

from __future__ import annotations

import ast
import importlib.metadata
import json
import shutil
import subprocess
import sys
import textwrap
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from sb3_uav.cli_args import BUILTIN_LEARNERS

ROOT = Path(__file__).resolve().parents[1]
DISTRIBUTION = "sb3-uav"
SOURCES = {"envs": "sb3_uav.envs", "sb3_uav": "sb3_uav", "tuning": "sb3_uav.tuning"}
"""The source folders and the packages they install as (pyproject.toml's package-dir)."""
PACKAGES = ("sb3_uav",)
"""The top-level names the project installs (no ``envs``, no ``tuning``: the names collide)."""
FOLDER_EXTRAS = {"envs": (), "sb3_uav": (), "tuning": ("tuning",)}
"""The extras whose requirements a source folder's modules may import besides the core ones."""
CLI_MODULE = "sb3_uav.cli.commands"
HEAVY = ("torch", "stable_baselines3", "matplotlib", "optuna")
"""Modules that ``sb3-uav --help`` and ``sb3-uav COMMAND --help`` must not import."""


@dataclass(frozen=True)
class Import:
    """One absolute import statement's top-level name.

    :param module: the importing module, dotted (``sb3_uav.evaluation``).
    :param path: its file.
    :param line: the statement's line.
    :param name: the imported top-level name (``scipy`` for ``from scipy import stats``).
    :param dotted: the whole imported module name (``scipy.stats``).
    :param lazy: True inside a function (runs when called, not on import).
    """

    module: str
    path: Path
    line: int
    name: str
    dotted: str
    lazy: bool

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


class _ImportCollector(ast.NodeVisitor):
    def __init__(self, module: str, path: Path) -> None:
        self.module, self.path = module, path
        self.imports: list[Import] = []
        self._depth = 0

    def _function(self, node: ast.AST) -> None:
        self._depth += 1
        self.generic_visit(node)
        self._depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_If(self, node: ast.If) -> None:
        # ``if TYPE_CHECKING:`` imports never run: only the type checker reads them.
        test = node.test
        if (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
        ):
            self._function(node)
        else:
            self.generic_visit(node)

    def _add(self, node: ast.stmt, dotted: str) -> None:
        self.imports.append(
            Import(
                self.module, self.path, node.lineno, dotted.split(".")[0], dotted, self._depth > 0
            )
        )

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level == 0:
            self._add(node, node.module)
            return
        # A relative import (envs/ uses them): the module it names, so the CLI's closure
        # follows it.
        package = self.module if self.path.name == "__init__.py" else self.module.rpartition(".")[0]
        base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
        self._add(node, f"{base}.{node.module}" if node.module else base)


def module_name(path: Path) -> str:
    """The installed module's dotted name (``envs/config.py``: ``sb3_uav.envs.config``)."""
    folder, *parts = path.relative_to(ROOT).with_suffix("").parts
    parts = [*SOURCES[folder].split("."), *parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_files() -> dict[str, Path]:
    """Every module of the project's packages, by installed dotted name."""
    return {
        module_name(path): path
        for folder in SOURCES
        for path in sorted((ROOT / folder).rglob("*.py"))
    }


def imports_of(path: Path) -> list[Import]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    collector = _ImportCollector(module_name(path), path)
    collector.visit(tree)
    return collector.imports


def docstring_of(path: Path) -> str:
    return ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""


def is_third_party(name: str) -> bool:
    return name not in sys.stdlib_module_names and name not in PACKAGES


def requirements_by_extra(requirements: list[str], extras: list[str]) -> dict[str, set[str]]:
    """Canonical distribution names per extra (``""``: the core requirements).

    :param requirements: ``Requires-Dist`` lines (``importlib.metadata.requires``).
    :param extras: the distribution's extras (``Provides-Extra``).
    """
    declared: dict[str, set[str]] = {extra: set() for extra in ("", *extras)}
    for text in requirements:
        requirement = Requirement(text)
        for extra in declared:
            if requirement.marker is None or requirement.marker.evaluate({"extra": extra}):
                declared[extra].add(canonicalize_name(requirement.name))
    # A requirement for every extra and for none is a core one; an extra lists what it adds.
    for extra in extras:
        declared[extra] -= declared[""]
    return declared


def installed_requirements() -> tuple[list[str], list[str]]:
    """The installed sb3-uav's ``Requires-Dist`` lines and extras."""
    metadata = importlib.metadata.metadata(DISTRIBUTION)
    return importlib.metadata.requires(DISTRIBUTION) or [], metadata.get_all("Provides-Extra") or []


def cli_import_closure(files: dict[str, Path]) -> set[str]:
    """The project modules that ``import sb3_uav.cli.commands`` loads: module-level imports only,
    parent packages included."""
    seen: set[str] = set()
    pending = [CLI_MODULE]
    while pending:
        module = pending.pop()
        parts = module.split(".")
        for end in range(1, len(parts) + 1):
            name = ".".join(parts[:end])
            if name in files and name not in seen:
                seen.add(name)
                for found in imports_of(files[name]):
                    if not found.lazy and found.name in PACKAGES:
                        pending.append(found.dotted)
                        # ``from sb3_uav import plots`` imports the module sb3_uav.analysis.plots.
                        pending.extend(
                            f"{found.dotted}.{alias.name}"
                            for alias in _from_names(files[name], found.line)
                        )
    return seen


def _from_names(path: Path, line: int) -> list[ast.alias]:
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.lineno == line:
            return node.names
    return []


def undeclared_imports(requirements: list[str], extras: list[str]) -> list[str]:
    """One line per third-party import of envs/, sb3_uav/ or tuning/ that the requirements
    do not provide where it is imported (empty: all declared). An import of the old top-level
    ``envs`` or ``tuning`` is one: no distribution provides it.

    envs/ and sb3_uav/ may import core requirements only, tuning/ also the ``tuning`` extra.
    Besides, a module of sb3_uav that documents an extra (``sb3-uav[EXTRA]`` in its
    docstring) may import that extra's requirements inside functions, or at module level
    if ``import sb3_uav.cli.commands`` does not load it, and the modules
    ``import sb3_uav.cli.commands`` loads may import nothing but core requirements at module level
    (the CLI must start without any extra).
    """
    declared = requirements_by_extra(requirements, extras)
    providers = importlib.metadata.packages_distributions()
    files = project_files()
    cli_modules = cli_import_closure(files)
    problems = []
    for module, path in files.items():
        folder = path.relative_to(ROOT).parts[0]
        documented = [extra for extra in extras if f"{DISTRIBUTION}[{extra}]" in docstring_of(path)]
        for found in imports_of(path):
            if not is_third_party(found.name):
                continue
            distributions = {canonicalize_name(d) for d in providers.get(found.name, [])}
            if not distributions:
                problems.append(f"{found.where()}: {found.name!r} is not installed")
                continue
            core_only = module in cli_modules and not found.lazy
            extras_allowed = [] if core_only else list(FOLDER_EXTRAS[folder])
            if folder == "sb3_uav" and (found.lazy or module not in cli_modules):
                extras_allowed += documented
            allowed = set(declared[""])
            for extra in extras_allowed:
                allowed |= declared.get(extra, set())
            if not distributions & allowed:
                problems.append(
                    f"{found.where()}: imports {found.name!r} (distribution "
                    f"{' or '.join(sorted(distributions))}), not a core requirement of "
                    f"{DISTRIBUTION}"
                    + "".join(f" nor one of its [{extra}] extra" for extra in extras_allowed)
                    + (
                        " (a module that sb3_uav.cli.commands loads, at module level)"
                        if core_only
                        else ""
                    )
                )
    return problems


def test_every_import_is_a_declared_requirement():
    problems = undeclared_imports(*installed_requirements())
    assert not problems, "\n".join(problems)


def test_a_missing_requirement_is_found():
    requirements, extras = installed_requirements()
    without_scipy = [line for line in requirements if Requirement(line).name != "scipy"]
    assert len(without_scipy) < len(requirements)
    problems = undeclared_imports(without_scipy, extras)
    assert any(
        line.startswith("sb3_uav/evaluation.py:") and "'scipy'" in line for line in problems
    ), problems
    # tuning/ needs its extra: without it, its Optuna imports are undeclared.
    problems = undeclared_imports(requirements, [e for e in extras if e != "tuning"])
    assert any(line.startswith("tuning/study.py:") and "'optuna'" in line for line in problems)


def test_the_installed_metadata_is_the_pyproject():
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = sorted(project.get("optional-dependencies", {}))

    def specifiers(lines: list[str]) -> dict[str, str]:
        parsed = (Requirement(line) for line in lines)
        return {canonicalize_name(r.name): str(r.specifier) for r in parsed}

    written = {"": specifiers(project["dependencies"])}
    written.update({e: specifiers(project["optional-dependencies"][e]) for e in extras})
    requirements, installed_extras = installed_requirements()
    installed: dict[str, dict[str, str]] = {extra: {} for extra in ("", *installed_extras)}
    for line in requirements:
        requirement = Requirement(line)
        marker = requirement.marker
        extra = (
            ""
            if marker is None
            else next(e for e in installed_extras if marker.evaluate({"extra": e}))
        )
        installed[extra][canonicalize_name(requirement.name)] = str(requirement.specifier)
    assert installed == written, (
        'the installed sb3-uav is not the pyproject\'s: rerun pip install -e ".[dev]"'
    )


def test_the_dev_extra_installs_the_tuning_extra():
    # CI installs ".[dev]" only and runs the tuning tests.
    requirements, extras = installed_requirements()
    declared = requirements_by_extra(requirements, extras)
    assert declared["tuning"] <= declared["dev"], sorted(declared["tuning"] - declared["dev"])


def test_envs_never_imports_torch_or_stable_baselines3():
    found = [
        f"{item.where()}: {item.dotted}"
        for module, path in project_files().items()
        if path.is_relative_to(ROOT / "envs")
        for item in imports_of(path)
        if item.name in ("torch", "stable_baselines3")
    ]
    assert not found


def test_the_cli_closure_is_followed():
    closure = cli_import_closure(project_files())
    assert {
        "sb3_uav.cli.commands",
        "sb3_uav.cli_args",
        "sb3_uav.envs",
        "sb3_uav.envs.config",
    } <= closure
    # envs/ and tuning/ import their modules relatively.
    assert {"sb3_uav.envs.batch", "sb3_uav.envs.uav_aoi.uav_aoi", "sb3_uav.tuning.cli"} <= closure
    assert "sb3_uav.tuning" in closure  # tuning/cli.py: from . import SAMPLERS
    assert "sb3_uav.tuning.study" not in closure and "sb3_uav.learners.factory" not in closure


def run_python(script: str, *argv: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script), *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_help_imports_no_heavy_module():
    done = run_python(
        f"""
        import contextlib, io, json, sys
        from sb3_uav.cli.commands import SUBCOMMANDS, build_parser, main

        heavy = {HEAVY!r}
        build_parser()
        print(sorted(m for m in heavy if m in sys.modules))
        helps = {{}}
        for argv in (["--help"], *([name, "--help"] for name in SUBCOMMANDS)):
            out = io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
                main(argv)
            helps[" ".join(argv)] = out.getvalue()
        print(sorted(m for m in heavy if m in sys.modules))
        print(json.dumps(sorted(name for name, text in helps.items() if "usage: sb3-uav" in text)))
        """
    )
    assert done.returncode == 0, done.stderr
    after_parser, after_helps, helped = done.stdout.splitlines()
    assert after_parser == "[]"
    assert after_helps == "[]"
    assert set(json.loads(helped)) >= {
        "--help",
        "evaluate --help",
        "train --help",
        "tune --help",
        "benchmark --help",
    }


def test_builtin_learner_names_are_the_learners():
    done = run_python(
        "import json; from sb3_uav.learners.registry import LEARNERS; "
        "print(json.dumps(sorted(LEARNERS)))"
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == sorted(BUILTIN_LEARNERS)


def _tuning_only_import_names() -> list[str]:
    """Import names of the distributions that only the ``tuning`` extra brings."""
    declared = requirements_by_extra(*installed_requirements())
    providers = importlib.metadata.packages_distributions()
    names = {
        name
        for name, distributions in providers.items()
        if {canonicalize_name(d) for d in distributions} <= declared["tuning"]
        and name.isidentifier()
    }
    assert "optuna" in names
    return sorted(names)


WITHOUT_TUNING = """
import sys
for name in {names!r}:
    sys.modules[name] = None  # "import optuna" now raises ModuleNotFoundError
{body}
"""
"""A script run as if the ``tuning`` extra were not installed."""


def run_without_tuning(body: str, *argv: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    script = WITHOUT_TUNING.format(names=_tuning_only_import_names(), body=textwrap.dedent(body))
    return run_python(script, *argv, cwd=cwd)


CLI = "from sb3_uav.cli.commands import main\nsys.exit(main(sys.argv[1:]))"


TUNING_WITHOUT_OPTUNA = ("sb3_uav.tuning", "sb3_uav.tuning.cli", "sb3_uav.tuning.samplers")
"""The modules of tuning/ that import without the ``tuning`` extra (the CLI needs the first two)."""


NEEDS_OPTUNA = ("sb3_uav.benchmark.grid",)
"""The modules of sb3_uav/ that need the ``tuning`` extra (the benchmark's ``--storage``)."""


def test_core_modules_import_without_the_tuning_extra():
    files = project_files()
    modules = [
        m
        for m, path in files.items()
        if not path.is_relative_to(ROOT / "tuning") and m not in NEEDS_OPTUNA
    ]
    assert set(TUNING_WITHOUT_OPTUNA) <= set(files)
    modules += TUNING_WITHOUT_OPTUNA
    done = run_without_tuning(
        f"""
        import importlib
        for module in {modules!r}:
            importlib.import_module(module)
        print("ok")
        """
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


@pytest.mark.slow
def test_evaluate_and_train_run_without_the_tuning_extra(tmp_path):
    evaluate = ["evaluate", "--policy", "greedy", "--episodes", "2", "--json", "--no-progress"]
    done = run_without_tuning(CLI, *evaluate)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["n_episodes"] == 2
    out = tmp_path / "models" / "ddpg"
    train = [
        "train", "--algo", "ddpg", "--env-steps", "20", "--eval-freq", "0", "--out", str(out),
        "--set", "num_uavs=2", "--set", "num_sensors=3", "--set", "episode_length=5",
        "--no-progress",
    ]  # fmt: skip
    done = run_without_tuning(CLI, *train, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert out.with_suffix(".zip").exists()


def test_tune_without_optuna_names_the_extra(tmp_path):
    done = run_without_tuning(CLI, "tune", "--algo", "ddpg", "--n-trials", "0", cwd=tmp_path)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "sb3-uav[tuning]" in lines[0] and 'pip install -e ".[tuning]"' in lines[0]
    assert not list(tmp_path.iterdir())  # no study, no storage file


def test_ci_installs_and_tests_through_the_readme_commands():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = {line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()}
    test_line = next(line for line in readme.splitlines() if line.endswith("python -m pytest -q"))
    commands = [command.strip() for command in test_line.split("&&")]
    assert commands[0].startswith("pip install torch==")
    for command in commands:
        assert command in ci, f"the README's {command!r} is not a line of .ci/run"
    # The other set-up command runs the main job, which CI runs too (its `main` step).
    main_line = next(
        line
        for line in readme.splitlines()
        if line.startswith(test_line.rsplit("&&", 1)[0]) and line != test_line
    )
    main_job = main_line.rsplit("&&", 1)[1].strip()
    assert main_job.startswith("sb3-uav compare ") and main_job in ci, main_job
    assert "python -m pytest -q -m slow" in readme
    assert "python -m pytest -q -m slow" in ci


def test_the_pyproject_lists_every_package_folder():
    # An explicit list (package-dir maps envs/ to sb3_uav.envs, which a find directive
    # cannot): a new subpackage must be added to it, or the wheel leaves it out.
    tomllib = pytest.importorskip("tomllib")
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"
    ]
    assert setuptools["package-dir"] == {
        package: folder for folder, package in SOURCES.items() if package != folder
    }
    folders = {module for module, path in project_files().items() if path.name == "__init__.py"}
    assert sorted(setuptools["packages"]) == sorted(folders)
    # Package data is named by the installed package.
    assert setuptools["package-data"]["sb3_uav.tuning"] == ["spaces/*.yaml"]


USERS_PACKAGES = """
import sys
from sb3_uav.envs import UAVAoIConfig
import sb3_uav.vec_env
from sb3_uav.cli.commands import SUBCOMMANDS
from sb3_uav.tuning import SAMPLERS
from sb3_uav.tuning.samplers import load_space
import envs
import tuning

assert envs.OWNER == "the user", envs.__file__
assert tuning.OWNER == "the user", tuning.__file__
assert UAVAoIConfig().num_uavs == 5
assert "tune" in SUBCOMMANDS and "tpe" in SAMPLERS
assert load_space("cadtc").parameters  # the package data of sb3_uav.tuning
print(sb3_uav.__file__)
"""
"""Run in a project of the user's with its own envs/ and tuning/ packages."""


def users_project(tmp_path: Path) -> Path:
    project = tmp_path / "project"
    for name in ("envs", "tuning"):
        (project / name).mkdir(parents=True)
        (project / name / "__init__.py").write_text('OWNER = "the user"\n', encoding="utf-8")
    return project


def test_a_users_envs_and_tuning_folders_do_not_shadow_the_installed_packages(tmp_path):
    done = run_python(USERS_PACKAGES, cwd=users_project(tmp_path))
    assert done.returncode == 0, done.stderr


@pytest.mark.slow
def test_the_wheel_has_only_sb3_uav_and_works_beside_a_users_envs_and_tuning(tmp_path):
    # Built from a copy of the sources, so the build leaves nothing in the checkout.
    source = tmp_path / "source"
    for name in ("pyproject.toml", "README.md"):
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, source / name)
    for folder in SOURCES:
        shutil.copytree(
            ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__")
        )
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    build = [*pip, "wheel", str(source), "--no-deps", "-q", "-w", str(wheels)]
    subprocess.run(build, check=True, capture_output=True, timeout=600)
    (wheel,) = wheels.glob("sb3_uav-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
    top_level = {
        name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")
    }
    assert top_level == set(PACKAGES)
    installed = {name for name in names if name.endswith(".py")}
    assert installed == {
        f"{module.replace('.', '/')}{'/__init__' if path.name == '__init__.py' else ''}.py"
        for module, path in project_files().items()
    }
    spaces = {name for name in names if name.startswith("sb3_uav/tuning/spaces/")}
    assert spaces == {f"sb3_uav/tuning/spaces/{p.name}" for p in ROOT.glob("tuning/spaces/*.yaml")}

    # The wheel's files in a fresh virtual environment (pip --target never touches this
    # environment's installation); the dependencies are this environment's site-packages,
    # added by a .pth line, which runs none of their .pth files (an editable sb3-uav's finder).
    site = tmp_path / "site"
    install = [*pip, "install", str(wheel), "--no-deps", "--no-index", "-q", "--target", str(site)]
    subprocess.run(install, check=True, capture_output=True, timeout=600)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    dependencies = [path for path in sys.path if "-packages" in path]
    Path(purelib, "sb3_uav_test.pth").write_text(
        "\n".join([str(site), *dependencies]) + "\n", encoding="utf-8"
    )
    done = subprocess.run(
        [python, "-c", USERS_PACKAGES],
        cwd=users_project(tmp_path),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()).is_relative_to(site)


TRACKED_ZIP_LIMIT_BYTES = 25_000_000
"""At most 25 MB of model zips in the tracked tree (docs/benchmark-data/README.md, "What is
tracked"): only the canonical 3-seed sets that the README's tables point to are committed."""


def tracked_zip_bytes(root: Path) -> dict[str, int]:
    """The size of every ``*.zip`` in git's index under ``root``, by path: the blob that the
    next commit holds, whatever the working tree has."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--stage", "*.zip"], cwd=root, capture_output=True, check=True
    ).stdout.decode()
    entries = [entry.split("\t", 1) for entry in listed.split("\0") if entry]
    blobs = {path: info.split()[1] for info, path in entries}
    sizes = subprocess.run(
        ["git", "cat-file", "--batch-check=%(objectsize)"],
        cwd=root,
        input="".join(f"{blob}\n" for blob in blobs.values()),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return {path: int(size) for path, size in zip(blobs, sizes, strict=True)}


def _git_checkout(root: Path) -> bool:
    if shutil.which("git") is None:
        return False
    done = subprocess.run(
        ["git", "rev-parse", "--show-toplevel"], cwd=root, capture_output=True, text=True
    )
    return done.returncode == 0 and Path(done.stdout.strip()).resolve() == root.resolve()


def test_the_tracked_model_zips_stay_within_25_mb():
    if not _git_checkout(ROOT):
        pytest.skip("not a git checkout (an sdist or a copy): nothing is tracked")
    sizes = tracked_zip_bytes(ROOT)
    total = sum(sizes.values())
    largest = sorted(sizes.items(), key=lambda item: -item[1])[:5]
    assert total <= TRACKED_ZIP_LIMIT_BYTES, (
        f"tracked model zips: {total / 1e6:.1f} MB in {len(sizes)} files, over "
        f"{TRACKED_ZIP_LIMIT_BYTES / 1e6:.0f} MB (docs/benchmark-data/README.md, 'What is "
        f"tracked'); the largest: {largest}"
    )


def test_the_tracked_zip_sizes_count_what_git_tracks(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("no git")
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "kept.zip").write_bytes(b"x" * 300)
    (tmp_path / "untracked.zip").write_bytes(b"x" * 5000)
    (tmp_path / "notes.txt").write_bytes(b"x" * 7000)
    subprocess.run(["git", "add", "a/kept.zip", "notes.txt"], cwd=tmp_path, check=True)
    assert tracked_zip_bytes(tmp_path) == {"a/kept.zip": 300}
