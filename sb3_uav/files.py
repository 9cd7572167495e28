"""Reading and writing the project's files: YAML mappings, atomic writes, one writer per
output.

Every result file is written to a temporary file in its own folder, flushed to disk and
renamed over the target (:func:`atomic_write`, :func:`write_text_atomic`), so a crash or a
full disk leaves the previous version intact and no temporary behind. :class:`OutputLock`
lets one process at a time write the outputs of one ``--out``.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import os
import secrets
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml


class ResultWriteError(OSError):
    """A result file could not be written (the message names it and says that its previous
    version, if any, is intact)."""


class OutputLocked(RuntimeError):
    """Another process writes the same outputs (the message names it by its PID)."""


MAX_YAML_BYTES = 10 * 2**20
"""The most a settings file (config, preset, hyperparameters, run record) may hold."""


class DuplicateKeyError(yaml.YAMLError):
    """A YAML mapping that gives one key twice (:class:`UniqueKeyLoader`)."""


class UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader refusing a mapping that gives one key twice (PyYAML keeps the last
    in silence); ``<<`` merges may still override what they merge in."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:
                    continue  # unhashable: the safe loader's own error says so
                if duplicate:
                    mark = key_node.start_mark
                    raise DuplicateKeyError(
                        f"the key {key!r} is given twice (again at line {mark.line + 1}, "
                        f"column {mark.column + 1}): keep one"
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)  # type: ignore[arg-type]


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """The mapping a YAML file holds; an empty file holds an empty one.

    :param path: the file.
    :param what: what the file is, to start the messages: ``"--config"``, ``"preset file"``.
    :raises ValueError: saying what is wrong, naming ``what`` and ``path``: the file cannot be
        read (e.g. it is missing), is not valid YAML, or holds something else than a mapping.
    """
    where = f"{what} {str(path)!r}"
    try:
        # Bounded: /dev/zero or a huge file is refused, not read until memory runs out.
        with Path(path).open("rb") as file:
            data = file.read(MAX_YAML_BYTES + 1)
    except OSError as error:
        raise ValueError(f"cannot read {where}: {error.strerror or error}") from None
    if len(data) > MAX_YAML_BYTES:
        raise ValueError(
            f"{where} is larger than {MAX_YAML_BYTES // 2**20} MiB: not a settings file"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{where} is not UTF-8 text: {error}") from None
    try:
        # A safe loader: these files are data, never code. A key given twice is refused.
        values = yaml.load(text, Loader=UniqueKeyLoader)
    except DuplicateKeyError as error:
        raise ValueError(f"{where}: {error}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"{where} is not valid YAML: {error}") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise ValueError(f"{where} must hold a mapping, got {type(values).__name__}")
    return values


@contextmanager
def atomic_write(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block
    ends without an error, removed otherwise (``path`` then keeps its previous content).

    The temporary name keeps ``path``'s suffix (SB3 appends ``.zip`` to a zip path without
    one) and starts with a dot. The file is flushed to disk before the rename.

    :param path: the file to write.
    :raises ResultWriteError: writing or renaming failed (e.g. the disk is full), naming
        ``path``; nothing is left behind.
    """
    target = Path(path)
    temporary = target.with_name(f".{target.stem}.{secrets.token_hex(4)}.tmp{target.suffix}")
    try:
        yield temporary
        with open(temporary, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, target)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        previous = "its previous version is intact" if target.exists() else "nothing was written"
        raise ResultWriteError(
            error.errno, f"cannot write {target}: {error.strerror or error}; {previous}"
        ) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write`); return ``path``."""
    with atomic_write(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def write_with(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """``write(temporary)`` then rename over ``path`` (:func:`atomic_write`): for writers that
    take a path, e.g. ``model.save`` or ``figure.savefig``."""
    with atomic_write(path) as temporary:
        write(temporary)
    return Path(path)


class OutputLock:
    """An exclusive lock on the outputs of one ``--out`` stem: ``STEM.lock`` beside them,
    held with ``fcntl.flock`` for as long as the ``with`` block runs (released by the OS if the
    process dies, so a crash never leaves a stale lock), holding the owner's PID.

    :param stem: the outputs' path without suffix (``models/NAME``).
    :raises OutputLocked: on entering, when another process holds it (named by its PID).
    """

    def __init__(self, stem: str | Path) -> None:
        stem = Path(stem)
        self.path = stem.parent / f"{stem.name}.lock"
        self._handle: Any = None

    def __enter__(self) -> OutputLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            handle = open(self.path, "a+", encoding="utf-8")
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                handle.seek(0)
                owner = handle.read().strip() or "unknown"
                handle.close()
                if error.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise OutputLocked(
                    f"{self.path.parent / self.path.stem} is being written by process {owner} "
                    f"(lock {self.path}): wait for it to finish, or write to another --out"
                ) from None
            # The file may have been removed by its last owner between our open and lock: a
            # lock on a removed file guards nothing, so take the one at the path instead.
            if self.path.exists() and os.stat(self.path).st_ino == os.fstat(handle.fileno()).st_ino:
                break
            handle.close()
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._handle = handle
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._handle is not None:
            self.path.unlink(missing_ok=True)
            self._handle.close()
            self._handle = None


def write_csv(
    path: str | Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None
) -> Path:
    """Write ``rows`` to the CSV file ``path`` atomically (a reader never sees half a table).

    :param path: the CSV file.
    :param rows: the rows (mappings of column name to value).
    :param columns: the header, in order (None: the union of the rows' keys, first seen first).
    """
    if columns is None:
        columns = list(dict.fromkeys(key for row in rows for key in row))
    with (
        atomic_write(path) as temporary,
        open(temporary, "w", newline="", encoding="utf-8") as handle,
    ):
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


BEST_SUFFIX = "_best"
"""What a run's chosen model adds to its name: ``NAME_best.zip`` beside ``NAME.zip``."""


def chosen_run_name(model_path: str | Path) -> str | None:
    """The run's ``NAME`` when ``model_path`` is the model a run chose on its evaluations
    (``NAME_best.zip``), else None."""
    stem = Path(model_path).name.removesuffix(".zip")
    return stem.removesuffix(BEST_SUFFIX) if stem.endswith(BEST_SUFFIX) else None
