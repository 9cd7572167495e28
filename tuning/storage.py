"""Optuna storages from a ``--storage`` string: SQLite by default, PostgreSQL for many workers.

- ``None`` / ``""``: the SQLite file :data:`DEFAULT_STORAGE_FILE` in the working directory,
  created on first use and resumed by the next call with the same study name.
- ``sqlite:///FILE``, ``postgresql://USER:PASSWORD@HOST:PORT/DB`` (any SQLAlchemy URL of the
  dialects in :data:`RDB_SCHEMES`; a ``postgresql://`` URL without a driver uses psycopg2, the
  one the ``tuning`` extra installs, see :func:`normalise_url`): Optuna's ``RDBStorage`` with
  a heartbeat, so a trial whose worker died (SIGKILL, lost machine) is failed after
  ``grace_period`` seconds by the next worker that starts a trial, and re-queued by
  ``RetryHeartbeatStaleTrialCallback``.
- ``journal:///PATH``: ``JournalStorage`` on a local append-only file, for many processes on
  one host without a database server (no heartbeat: see docs/tuning.md).
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optuna.exceptions import ExperimentalWarning
from optuna.storages import (
    BaseStorage,
    JournalStorage,
    RDBStorage,
    RetryHeartbeatStaleTrialCallback,
)
from optuna.storages.journal import JournalFileBackend
from sqlalchemy.exc import IntegrityError, ProgrammingError

DEFAULT_STORAGE_FILE = "sb3-uav-studies.db"
"""The default storage: this SQLite file in the working directory."""

RDB_SCHEMES = ("sqlite", "postgresql", "mysql")
"""SQLAlchemy dialects accepted as ``--storage`` (``dialect+driver://`` too)."""

JOURNAL_PREFIX = "journal://"

_CREATE_ATTEMPTS = 4

_USAGE = (
    "use sqlite:///FILE.db, postgresql://USER:PASSWORD@HOST:PORT/DATABASE, "
    "mysql+pymysql://USER:PASSWORD@HOST/DATABASE or journal:///PATH/FILE.log"
)


class StorageError(ValueError):
    """A ``--storage`` string that names no usable storage (the message says why)."""


@dataclass(frozen=True)
class Heartbeat:
    """How RDB storages detect dead workers.

    :param interval: seconds between a running trial's heartbeats (>= 1).
    :param grace_period: seconds without a heartbeat after which a trial is stale, larger
        than ``interval`` (None: Optuna's default, twice the interval).
    :param max_retry: times a stale trial is re-queued (None: no limit).
    """

    interval: int = 60
    grace_period: int | None = None
    max_retry: int | None = 3

    def __post_init__(self) -> None:
        for name in ("interval", "grace_period", "max_retry"):
            value = getattr(self, name)
            minimum = 0 if name == "max_retry" else 1
            if value is None and name != "interval":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise ValueError(f"heartbeat {name} must be an integer >= {minimum}, got {value!r}")
        if self.grace_period is not None and self.grace_period <= self.interval:
            raise ValueError(
                f"--grace-period {self.grace_period} must be larger than --heartbeat-interval "
                f"{self.interval} (a live trial beats once per interval): give at least "
                f"{self.interval + 1}, or leave it out for twice the interval"
            )


def default_storage_url(directory: str | Path | None = None) -> str:
    """``sqlite:///`` URL of :data:`DEFAULT_STORAGE_FILE` in ``directory`` (default: cwd)."""
    path = Path(directory if directory is not None else Path.cwd()) / DEFAULT_STORAGE_FILE
    return f"sqlite:///{path.resolve()}"


def redact(url: str) -> str:
    """``url`` with its password replaced by ``***`` (for messages and logs)."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        # Not a parseable URL: it carries no password field to hide.
        return url


def normalise_url(url: str) -> str:
    """``url`` with the PostgreSQL driver made explicit where SQLAlchemy would pick another.

    SQLAlchemy 2.1 maps a driver-less ``postgresql://`` to psycopg 3, while the ``tuning``
    extra installs psycopg2 (``psycopg2-binary``): ``postgresql://...`` becomes
    ``postgresql+psycopg2://...`` when psycopg2 is importable. A URL naming its driver
    (``postgresql+psycopg://``) and every other URL are returned unchanged.

    :param url: a ``--storage`` URL.
    """
    scheme, separator, rest = url.partition("://")
    if separator and scheme == "postgresql" and importlib.util.find_spec("psycopg2") is not None:
        return f"postgresql+psycopg2://{rest}"
    return url


def make_storage(url: str | None, heartbeat: Heartbeat | None = None) -> BaseStorage:
    """The Optuna storage named by ``url`` (see the module docstring); StorageError if none.

    :param url: the ``--storage`` string; None or ``""`` for the default SQLite file.
    :param heartbeat: heartbeat settings of RDB storages (default: :class:`Heartbeat()`).
    """
    heartbeat = heartbeat if heartbeat is not None else Heartbeat()
    if not url:
        url = default_storage_url()
    if not isinstance(url, str):
        raise StorageError(f"--storage must be a string, got {type(url).__name__}; {_USAGE}")
    if url.startswith(JOURNAL_PREFIX):
        return _journal_storage(url)
    scheme, separator, _ = url.partition("://")
    dialect = scheme.split("+", 1)[0]
    if not separator or dialect not in RDB_SCHEMES:
        raise StorageError(f"unsupported --storage {redact(url)!r}: {_USAGE}")
    engine_kwargs: dict[str, Any]
    if dialect == "sqlite":
        _check_sqlite_path(url)
        # Several workers of one host share the file: wait for its lock instead of failing.
        engine_kwargs = {"connect_args": {"timeout": 60}}
    else:
        # Connections of a long trial idle for minutes; check them before use.
        engine_kwargs = {"pool_pre_ping": True}
    failure: Exception | None = None
    for attempt in range(_CREATE_ATTEMPTS):
        try:
            return _rdb_storage(normalise_url(url), engine_kwargs, heartbeat)
        except ModuleNotFoundError as error:
            raise StorageError(
                f"--storage {redact(url)!r} needs the Python driver {error.name!r}, which is "
                "not installed (PostgreSQL: pip install psycopg2-binary)"
            ) from None
        except (IntegrityError, ProgrammingError) as error:
            # Workers starting together on an empty database race to create Optuna's
            # tables; the loser finds them made on its next try.
            failure = error
            time.sleep(0.2 * 2**attempt)
        except Exception as error:
            failure = error
            break
    # SQLAlchemy's errors (bad URL, refused connection, authentication) carry the reason on
    # their first line; the rest is a long SQL dump.
    text = str(failure).strip()
    reason = text.splitlines()[0] if text else type(failure).__name__
    raise StorageError(f"cannot open --storage {redact(url)!r}: {reason}")


def _rdb_storage(url: str, engine_kwargs: dict[str, Any], heartbeat: Heartbeat) -> RDBStorage:
    with warnings.catch_warnings():
        # Heartbeats are marked experimental since Optuna 2.9; they are the only way to
        # recover the trials of dead workers.
        warnings.simplefilter("ignore", ExperimentalWarning)
        return RDBStorage(
            url,
            engine_kwargs=engine_kwargs,
            heartbeat_interval=heartbeat.interval,
            grace_period=heartbeat.grace_period,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                max_retry=heartbeat.max_retry
            ),
        )


def _check_sqlite_path(url: str) -> None:
    path_text = url.partition("://")[2]
    if not path_text.startswith("/"):
        raise StorageError(
            f"--storage {url!r}: a SQLite URL is sqlite:///RELATIVE or sqlite:////ABS"
        )
    path = Path(path_text[1:])
    if path_text[1:] in ("", ":memory:"):
        raise StorageError(
            f"--storage {url!r}: an in-memory database cannot be shared or resumed; name a file"
        )
    if not path.parent.exists():
        raise StorageError(
            f"cannot open --storage {url!r}: folder {str(path.parent)!r} does not exist"
        )


def _journal_storage(url: str) -> JournalStorage:
    path_text = url[len(JOURNAL_PREFIX) :]
    if not path_text.startswith("/") or len(path_text) < 2:
        raise StorageError(
            f"--storage {url!r}: a journal is journal:///RELATIVE or journal:////ABS"
        )
    path = Path(path_text[1:])
    if not path.parent.exists():
        raise StorageError(
            f"cannot open --storage {url!r}: folder {str(path.parent)!r} does not exist"
        )
    return JournalStorage(JournalFileBackend(str(path)))
