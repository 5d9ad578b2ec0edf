"""nimblenav.validators: accepted values convert, refused ones raise "X must be …, got …"."""
from __future__ import annotations

import contextlib
import math

import pytest

from nimblenav.validators import as_bool, as_choice, as_float, as_int

DoesNotRaise = contextlib.ExitStack


class DomainError(ValueError):
    pass


@pytest.mark.parametrize(
    ("value", "kwargs", "expected", "exception"),
    [
        (1, {}, 1.0, DoesNotRaise()),
        ("2.5", {}, 2.5, DoesNotRaise()),
        (True, {}, 1.0, DoesNotRaise()),
        ("x", {}, None, pytest.raises(ValueError, match=r"^v must be a number, got 'x'$")),
        (None, {}, None, pytest.raises(ValueError, match=r"^v must be a number, got None$")),
        (math.nan, {}, None, pytest.raises(ValueError, match=r"^v must be finite, got nan$")),
        ("inf", {}, None, pytest.raises(ValueError, match=r"^v must be finite, got 'inf'$")),
        (math.inf, {"finite": False}, math.inf, DoesNotRaise()),
        ("1.0", {"strict": True}, None, pytest.raises(ValueError, match="v must be a number, got '1.0'")),
        (True, {"strict": True}, None, pytest.raises(ValueError, match="v must be a number, got True")),
        (3, {"strict": True}, 3.0, DoesNotRaise()),
        (0, {"minimum": 0}, 0.0, DoesNotRaise()),
        (0, {"minimum": 0, "exclusive_minimum": True}, None, pytest.raises(ValueError, match=r"v must be > 0, got 0")),
        (-1, {"minimum": 0}, None, pytest.raises(ValueError, match=r"v must be >= 0, got -1")),
        (2, {"maximum": 1.5}, None, pytest.raises(ValueError, match=r"v must be <= 1.5, got 2")),
    ],
)
def test_as_float(value, kwargs, expected, exception) -> None:
    with exception:
        assert as_float(value, "v", **kwargs) == expected


@pytest.mark.parametrize(
    ("value", "kwargs", "expected", "exception"),
    [
        (3, {}, 3, DoesNotRaise()),
        (3.0, {}, 3, DoesNotRaise()),
        (" 4 ", {}, 4, DoesNotRaise()),
        (3.5, {}, None, pytest.raises(ValueError, match=r"n must be an integer, got 3.5")),
        (True, {}, None, pytest.raises(ValueError, match=r"n must be an integer, got True")),
        ("4", {"strict": True}, None, pytest.raises(ValueError, match=r"n must be an integer, got '4'")),
        (0, {"minimum": 1}, None, pytest.raises(ValueError, match=r"n must be an integer >= 1, got 0")),
        (9, {"maximum": 8}, None, pytest.raises(ValueError, match=r"n must be an integer <= 8, got 9")),
    ],
)
def test_as_int(value, kwargs, expected, exception) -> None:
    with exception:
        assert as_int(value, "n", **kwargs) == expected


@pytest.mark.parametrize(
    ("value", "strict", "expected", "exception"),
    [
        (True, False, True, DoesNotRaise()),
        (False, True, False, DoesNotRaise()),
        ("TRUE", False, True, DoesNotRaise()),
        (" yes ", False, True, DoesNotRaise()),
        ("1", False, True, DoesNotRaise()),
        ("No", False, False, DoesNotRaise()),
        ("0", False, False, DoesNotRaise()),
        ("false", False, False, DoesNotRaise()),
        (1, False, True, DoesNotRaise()),
        (0.0, False, False, DoesNotRaise()),
        ("maybe", False, None, pytest.raises(ValueError, match=r"^b must be true or false, got 'maybe'$")),
        ("true", True, None, pytest.raises(ValueError, match=r"b must be true or false, got 'true'")),
        (1, True, None, pytest.raises(ValueError, match=r"b must be true or false, got 1")),
        (None, False, None, pytest.raises(ValueError, match=r"b must be true or false, got None")),
    ],
)
def test_as_bool(value, strict, expected, exception) -> None:
    with exception:
        assert as_bool(value, "b", strict=strict) is expected


def test_as_choice() -> None:
    assert as_choice("png", "format", ("jpeg", "png")) == "png"
    with pytest.raises(ValueError, match=r"^format must be one of jpeg, png, got 'gif'$"):
        as_choice("gif", "format", ("jpeg", "png"))


@pytest.mark.parametrize("call", [
    lambda: as_float("x", "v", error=DomainError),
    lambda: as_float(5, "v", maximum=1, error=DomainError),
    lambda: as_int("x", "v", error=DomainError),
    lambda: as_bool("x", "v", error=DomainError),
    lambda: as_choice("x", "v", ["y"], error=DomainError),
])
def test_error_class_is_the_callers(call) -> None:
    with pytest.raises(DomainError):
        call()
