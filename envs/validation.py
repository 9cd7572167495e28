"""Input checks shared by every view of the core: real-valued arrays, seeds and reset options.

Each check raises before anything is changed, with a message naming the argument and what
was expected: ``TypeError`` for a value of the wrong kind (bool, complex, strings, None, an
object), ``ValueError`` for a value of the right kind but the wrong shape or range.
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


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` as a Python int (numpy integers accepted), or None.

    :raises TypeError: not None and not an integer (``True``, ``1.5``, ``"3"``).
    :raises ValueError: a negative integer.
    """
    if seed is None:
        return None
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"{name} must be None or an integer >= 0, got {describe(seed)}")
    if seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed}")
    return int(seed)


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
