"""The former top-level names ``envs`` and ``tuning``, as aliases of the installed packages.

The folders ``envs/`` and ``tuning/`` install as ``sb3_uav.envs`` and ``sb3_uav.tuning`` only
(pyproject.toml's ``package-dir``): top-level ``envs`` and ``tuning`` are names users' projects
and other distributions have packages of their own for. Where such a folder is still
importable by its old name (a source checkout's root on ``sys.path``), its ``__init__.py``
calls :func:`alias_package`: ``import tuning`` and ``import tuning.X`` then give the modules
``sb3_uav.tuning`` and ``sb3_uav.tuning.X`` themselves, never a second copy loaded from the
folder (whose classes would fail isinstance checks against the first's).

Standard library only: ``envs`` imports no torch or SB3 and ``tuning`` no Optuna through it.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from importlib import import_module
from importlib.abc import Loader, MetaPathFinder
from importlib.machinery import ModuleSpec
from importlib.util import find_spec
from types import ModuleType

__all__ = ["alias_package"]


class _AliasLoader(Loader):
    """Loads ``old.X`` as the module ``new.X`` itself, importing that one if need be."""

    def __init__(self, target: str) -> None:
        self.target = target
        self._spec: ModuleSpec | None = None

    def create_module(self, spec: ModuleSpec) -> ModuleType:
        module = import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # The import system has just given the module the alias's spec: it keeps its own.
        module.__spec__ = self._spec


class _AliasFinder(MetaPathFinder):
    """Finds ``old.X`` as ``new.X``; first on ``sys.meta_path``, or the path finder would load
    ``old.X`` from the folder again (``old``'s ``__path__`` is the folder)."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None = None,
        target: ModuleType | None = None,
    ) -> ModuleSpec | None:
        if not fullname.startswith(f"{self.old}."):
            return None
        name = self.new + fullname.removeprefix(self.old)
        if find_spec(name) is None:
            return None  # not a module of ours: the usual "No module named" error
        return ModuleSpec(fullname, _AliasLoader(name))


def alias_package(old: str, new: str) -> ModuleType:
    """Make ``old`` and every ``old.X`` names of the package ``new`` and its modules ``new.X``.

    Imports ``new`` and puts it in ``sys.modules`` as ``old`` (the import system returns what
    ``sys.modules`` holds for ``old`` once ``old``'s ``__init__.py`` has run, so calling this
    from it hands out ``new``), aliases the modules of ``new`` loaded so far and imports
    later ones on demand: nothing is imported that ``new`` does not import itself.

    :param old: the former name (``"tuning"``).
    :param new: the installed package (``"sb3_uav.tuning"``).
    :returns: the package ``new``.
    """
    package = import_module(new)
    for name, module in list(sys.modules.items()):
        if name == new or name.startswith(f"{new}."):
            sys.modules[old + name.removeprefix(new)] = module
    if not any(isinstance(f, _AliasFinder) and f.old == old for f in sys.meta_path):
        sys.meta_path.insert(0, _AliasFinder(old, new))
    return package
