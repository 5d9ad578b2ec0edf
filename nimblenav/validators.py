"""Checked conversions for values from YAML files, ROS parameters and command lines (ROS-free).

Every error reads ``"<name> must be …, got <value>"`` so a user sees which value is wrong and what
it should be. Callers pass ``name`` with whatever context they have (``"~global_costmap/width"``,
``"m.yaml: pool[0] x"``) and may pass ``error`` to raise their own ``ValueError`` subclass.

Example::

    >>> as_float("0.5", "~controller_frequency", minimum=0.0)
    0.5
    >>> as_bool("Yes", "--rviz")
    True
    >>> as_choice("png", "format", ("jpeg", "png"))
    'png'
"""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence, Type, TypeVar

T = TypeVar("T")

#: Strings read as booleans: what roslaunch args, rosparam strings and command lines carry.
TRUE_STRINGS = ("true", "1", "yes")
FALSE_STRINGS = ("false", "0", "no")


def _fail(error: Type[Exception], name: str, expected: str, value: Any) -> Exception:
    return error(f"{name} must be {expected}, got {value!r}")


def _check_range(number: float, name: str, minimum: Optional[float], maximum: Optional[float],
                 exclusive_minimum: bool, error: Type[Exception]) -> None:
    if minimum is not None:
        if exclusive_minimum and not number > minimum:
            raise error(f"{name} must be > {minimum:g}, got {number:g}")
        if not exclusive_minimum and not number >= minimum:
            raise error(f"{name} must be >= {minimum:g}, got {number:g}")
    if maximum is not None and not number <= maximum:
        raise error(f"{name} must be <= {maximum:g}, got {number:g}")


def as_float(value: Any, name: str, *, minimum: Optional[float] = None, maximum: Optional[float] = None,
             exclusive_minimum: bool = False, finite: bool = True, strict: bool = False,
             error: Type[Exception] = ValueError) -> float:
    """``value`` as a float, or ``error`` naming ``name`` and the value.

    Args:
        value: the raw value.
        name: how the user knows the value (parameter, field or option name, with context).
        minimum: lowest allowed value (inclusive, or exclusive with ``exclusive_minimum``).
        maximum: highest allowed value (inclusive).
        exclusive_minimum: ``minimum`` itself is refused (``must be > minimum``).
        finite: refuse nan and ±inf.
        strict: accept only int and float (no bool, no numeric string); YAML files use this so a
            quoted "1.0" or ``true`` is reported rather than silently read.
        error: the exception class raised.
    """
    if strict:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(error, name, "a number", value)
        number = float(value)
    else:
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise _fail(error, name, "a number", value) from None
    if finite and not math.isfinite(number):
        raise _fail(error, name, "finite", value)
    _check_range(number, name, minimum, maximum, exclusive_minimum, error)
    return number


def as_int(value: Any, name: str, *, minimum: Optional[int] = None, maximum: Optional[int] = None,
           strict: bool = False, error: Type[Exception] = ValueError) -> int:
    """``value`` as an int, or ``error``; floats are accepted only when whole (``3.0``).

    ``strict`` accepts only a real int (no bool, float or string), as YAML files should give.
    """
    if isinstance(value, bool):
        raise _fail(error, name, "an integer", value)
    if isinstance(value, int):
        number = value
    elif strict:
        raise _fail(error, name, "an integer", value)
    elif isinstance(value, float) and value.is_integer():
        number = int(value)
    elif isinstance(value, str):
        try:
            number = int(value.strip())
        except ValueError:
            raise _fail(error, name, "an integer", value) from None
    else:
        raise _fail(error, name, "an integer", value)
    if minimum is not None and number < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and number > maximum:
        raise error(f"{name} must be an integer <= {maximum}, got {value!r}")
    return number


def as_bool(value: Any, name: str, *, strict: bool = False, error: Type[Exception] = ValueError) -> bool:
    """``value`` as a bool, or ``error``.

    Accepts a bool; unless ``strict``, also a number (rosparam may hold 0/1) and the strings
    true/false/1/0/yes/no in any case and with surrounding blanks (roslaunch args are strings).
    """
    if isinstance(value, bool):
        return value
    if not strict:
        if isinstance(value, (int, float)):
            return bool(value)
        if isinstance(value, str):
            text = value.strip().lower()
            if text in TRUE_STRINGS:
                return True
            if text in FALSE_STRINGS:
                return False
    raise _fail(error, name, "true or false", value)


def as_choice(value: T, name: str, choices: Sequence[T], *, error: Type[Exception] = ValueError) -> T:
    """``value`` if it is one of ``choices``, else ``error`` listing them."""
    if value not in choices:
        raise _fail(error, name, "one of " + ", ".join(str(c) for c in choices), value)
    return value
