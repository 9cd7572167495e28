"""Trained models that a benchmark evaluates as a method of its own, without training them.

A preset's ``models`` maps a method name to a path template of model files, one per lambda and
seed, e.g. ``{ddpg-tuned: runs/fig4/ddpg_lam{aoi_weight}_seed{seed}_best.zip}``. Models trained
by ``sb3-uav train`` with other settings than the preset's (a tuned set, a longer budget, a
model chosen on validation layouts) then sit in Fig. 4, the table and the hypervolumes beside
the methods the benchmark runs itself, evaluated on the same held-out layouts.
:func:`load_trained` loads a job's model through the resolver (``sb3_uav.analysis.methods``),
checked against the job's scenario.
"""

from __future__ import annotations

import hashlib
import string
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_uav.files import chosen_run_name

if TYPE_CHECKING:
    from sb3_uav.analysis.methods import Method
    from sb3_uav.envs.config import UAVAoIConfig

TEMPLATE_FIELDS = ("aoi_weight", "seed")
"""The placeholders a path template may use: ``{aoi_weight}`` (written as ``0.5``, ``0``,
``1``, the way run names write lambda) and ``{seed}``."""


def model_file(template: str, aoi_weight: float, seed: int) -> Path:
    """The model file of ``template`` at ``aoi_weight`` and ``seed``."""
    return Path(template.format(aoi_weight=f"{aoi_weight:g}", seed=int(seed)))


def check_models(where: str, models: Any, taken: set[str]) -> None:
    """Raise ValueError (the message says what is wrong) unless ``models`` maps new method
    names (none of ``taken``) to path templates that format with :data:`TEMPLATE_FIELDS`.

    :param where: what to name in the message (the preset).
    :param models: the preset's ``models`` value.
    :param taken: the names of the learners and heuristics.
    """
    if not isinstance(models, dict):
        raise ValueError(f"{where}: models must map method names to model path templates")
    for name, template in models.items():
        if not isinstance(name, str) or not name or name in taken:
            raise ValueError(
                f"{where}: models: {name!r} must be a new method name, not empty and not a "
                f"learner's or heuristic's ({sorted(taken)})"
            )
        if not isinstance(template, str) or not template.endswith(".zip"):
            raise ValueError(
                f"{where}: models.{name} must be the path of a .zip model file (with "
                f"{{aoi_weight}} and {{seed}} where they change), got {template!r}"
            )
        why = _template_problem(template)
        if why is not None:
            raise ValueError(
                f"{where}: models.{name}: {template!r} may use only the placeholders "
                f"{{aoi_weight}} and {{seed}} ({why})"
            )


def _template_problem(template: str) -> str | None:
    """Why ``template`` is no path template of :data:`TEMPLATE_FIELDS`, or None. Each field is
    one of those names, with a format spec at most: no attribute or index
    (``{aoi_weight.__class__}`` formats into a path too), no conversion, no nested field."""
    try:
        fields = [
            (field, spec, conversion)
            for _, field, spec, conversion in string.Formatter().parse(template)
            if field is not None
        ]
    except ValueError as error:
        return f"ValueError: {error}"
    for field, spec, conversion in fields:
        if field not in TEMPLATE_FIELDS:
            return f"{{{field}}} is none of them"
        if conversion is not None or "{" in (spec or ""):
            return f"{{{field}}} has a conversion or a nested field"
    try:
        model_file(template, 0.5, 0)
    except (KeyError, IndexError, ValueError, TypeError) as error:
        return f"{type(error).__name__}: {error}"
    return None


def file_digest(path: Path) -> str | None:
    """The SHA-256 of a model file (None while it does not exist): in a job's settings, so a
    result of another file under the same name is never reused."""
    if not path.is_file():
        return None
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def unfinished(path: Path) -> str | None:
    """Why the model ``path`` may not be final yet, or None. A run's chosen model
    (``NAME_best.zip``) is rewritten at each better evaluation while the run trains; it is
    final once the run has written its ``NAME.zip``."""
    run_name = chosen_run_name(path)
    if run_name is None:
        return None
    final = path.with_name(f"{run_name}.zip")
    if final.exists():
        return None
    return (
        f"its run has not finished ({final.name} is missing): {path.name} is the best model "
        "so far of a run still training, or of one that stopped"
    )


def differing(expected: dict[str, Any], found: dict[str, Any]) -> list[str]:
    """The keys whose values differ between two mappings (missing on one side included)."""
    return sorted(k for k in set(expected) | set(found) if expected.get(k) != found.get(k))


def load_trained(path: Path, config: UAVAoIConfig) -> Method:
    """The model ``path`` as a ``"model"`` job evaluates it, checked first: the file exists,
    its run has finished (:func:`unfinished`), it resolves (``sb3_uav.analysis.methods.
    resolve_model``: its run record read once and checked against the zip) and that record
    gives the job's scenario, so that no point is plotted at another lambda or in another
    scenario. The check before a benchmark's first run and the run itself both load it here.

    :param path: the model file of the job.
    :param config: the job's scenario (at its lambda).
    :raises ValueError: naming the file and what is wrong with it.
    """
    from sb3_uav.analysis.methods import resolve_model

    if not path.is_file():
        raise ValueError(f"no model file {path}")
    reason = unfinished(path)
    if reason is not None:
        raise ValueError(f"{path}: {reason}")
    try:
        method = resolve_model(path)
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None
    # A model saved from Python (no run record) has no scenario to compare.
    if method.trained_config is not None:
        wanted, found = config.to_dict(), method.trained_config.to_dict()
        changed = differing(wanted, found)
        if changed:
            changes = ", ".join(
                f"{key} {found.get(key)!r}, not {wanted.get(key)!r}" for key in changed
            )
            raise ValueError(
                f"{path} was trained with other scenario values than the job's ({changes})"
            )
    return method
