"""Input checks shared by the whole project: real-valued arrays, counts, seeds, finite
floats and reset options.

Each check raises before anything is changed, with a message naming the argument and what
was expected. A scalar check (:func:`check_int`, :func:`check_positive_int`,
:func:`check_non_negative_int`, :func:`check_seed`, :func:`check_finite_float`) raises
``ValueError`` for any bad value, of the wrong kind (bool, a float for an integer, a string)
or out of range, and accepts numpy scalars as their Python counterparts; :func:`real_array`
raises ``TypeError`` for an array of the wrong kind (as NumPy does) and ``ValueError`` for
the wrong shape.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

# dtype kinds of real numbers: floats, signed and unsigned integers (bool is kind "b").
REAL_KINDS = "fiu"
# The largest finite float64: an action check ``max |a| <= FLOAT_MAX`` fails for NaN and inf.
FLOAT_MAX = float(np.finfo(np.float64).max)


def describe(value: Any) -> str:
    """A short description of ``value`` for an error message: its repr when short, else its
    type (with the shape and dtype of an array)."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    if len(text) <= 60:
        return f"{text} ({type(value).__name__})"
    return f"a {type(value).__name__}"


def real_array(value: Any, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array, checked to hold real numbers (of ``shape`` if given).

    :param value: an array, a nested sequence of numbers, a scalar.
    :param name: what ``value`` is, for the messages (``"action of uav_0"``).
    :param shape: the required shape; ``None`` accepts any.
    :raises TypeError: ``value`` does not hold real numbers: None, strings, bools, complex
        numbers, objects (a bool is not a number here: ``True`` as a velocity is a bug).
    :raises ValueError: a ragged sequence, or a shape other than ``shape``.
    """
    expected = "real numbers" if shape is None else f"real numbers of shape {shape}"
    try:
        array = np.asarray(value)
    except ValueError as error:  # a ragged nested sequence
        raise ValueError(f"{name} must be {expected}, got a ragged sequence ({error})") from None
    if array.dtype.kind not in REAL_KINDS:
        raise TypeError(f"{name} must be {expected} (floats or integers), got {describe(value)}")
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array.astype(np.float64, copy=False)


def check_int(value: Any, name: str, minimum: int = 0) -> int:
    """``value`` as a Python int (numpy integers accepted), checked to be ``>= minimum``.

    :param value: the value given.
    :param name: the argument's name, to start the message.
    :param minimum: the smallest value allowed.
    :raises ValueError: not an integer (``True``, ``1.5``, ``"3"``) or below ``minimum``.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {describe(value)}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def check_positive_int(value: Any, name: str) -> int:
    """:func:`check_int` with ``minimum = 1``: a count (env copies, episodes, steps)."""
    return check_int(value, name, 1)


def check_non_negative_int(value: Any, name: str) -> int:
    """:func:`check_int` with ``minimum = 0``."""
    return check_int(value, name, 0)


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` as a Python int (numpy integers accepted), or None.

    :raises ValueError: not None and not an integer >= 0 (``True``, ``1.5``, ``"3"``, ``-1``).
    """
    if seed is None:
        return None
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"{name} must be None or an integer >= 0, got {describe(seed)}")
    if seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed}")
    return int(seed)


def check_finite_float(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> float:
    """``value`` as a Python float, checked to be a finite real number in ``[low, high]``.

    :param value: the value given (ints and numpy reals accepted, bool refused).
    :param name: the argument's name, to start the message.
    :param low: the smallest value allowed (None: no bound).
    :param high: the largest value allowed (None: no bound).
    :param low_open: ``low`` itself is not allowed (``> low``).
    :raises ValueError: not a finite real number, or outside the bounds.
    """
    above = ">" if low_open else ">="
    bounds = (
        f" in {'(' if low_open else '['}{low}, {high}]"
        if low is not None and high is not None
        else (f" {above} {low}" if low is not None else (f" <= {high}" if high is not None else ""))
    )
    what = f"{name} must be a finite number{bounds}"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ValueError(f"{what}, got {describe(value)}")
    number = float(value)
    if not np.isfinite(number):
        raise ValueError(f"{what}, got {number}")
    below = low is not None and (number <= low if low_open else number < low)
    if below or (high is not None and number > high):
        raise ValueError(f"{what}, got {number}")
    return number


def check_options(options: Any, known: tuple[str, ...]) -> dict[str, Any]:
    """Reset ``options`` as a fresh dict ({} for None).

    :param known: the option names the env reads, for the message.
    :raises TypeError: ``options`` is neither None nor a mapping.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(
            f"reset options must be None or a dict with keys among {list(known)}, "
            f"got {describe(options)}"
        )
    return dict(options)
