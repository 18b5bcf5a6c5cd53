"""The input checks (physics.validation), pinned by their exact messages: each error names the field and
the reason, and each accepted value comes back in its checked type."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
from conftest import error_of

from dualgraph.physics.errors import ValidationError
from dualgraph.physics.validation import (
    _short,
    require_int,
    require_list,
    require_mapping,
    require_number,
    require_range,
    require_vec2,
)


def test_number_accepts_ints_floats_and_numpy_numbers_as_float():
    for v, want in ((3, 3.0), (2.5, 2.5), (np.float32(1.5), 1.5), (np.int64(7), 7.0), (-0.0, 0.0)):
        got = require_number(v, "f")
        assert type(got) is float and got == want


@pytest.mark.parametrize(
    "value, reason",
    [(True, "must be a number, got True"), ("1", "must be a number, got '1'"),
     (None, "must be a number, got None"), (np.str_("x"), "must be a number, got np.str_('x')"),
     (float("nan"), "must be finite, got nan"), (float("-inf"), "must be finite, got -inf"),
     (np.float64("inf"), "must be finite, got inf"),
     (10**400, "must be finite, got an integer of about 1e400"),
     (-(10**400), "must be finite, got an integer of about 1e400")],
)  # fmt: skip
def test_number_refusals_name_the_field_and_reason(value, reason):
    assert error_of(require_number, value, "a.b") == ("a.b", reason)


def test_int_bounds_are_half_open_and_named():
    assert require_int(0, "k", 0, 3) == 0 and require_int(2, "k", 0, 3) == 2
    assert type(require_int(np.int32(2), "k")) is int
    assert require_int(-(10**30), "k") == -(10**30)  # no bound: any int
    assert error_of(require_int, -1, "k", 0, 3) == ("k", "must be >= 0, got -1")
    assert error_of(require_int, 3, "k", 0, 3) == ("k", "must be < 3, got 3")
    assert error_of(require_int, 5, "k", hi=5) == ("k", "must be < 5, got 5")
    assert error_of(require_int, -5, "k", lo=-4) == ("k", "must be >= -4, got -5")
    assert error_of(require_int, 1.0, "k") == ("k", "must be an integer, got 1.0")
    assert error_of(require_int, False, "k") == ("k", "must be an integer, got False")
    assert error_of(require_int, "2", "k", 0) == ("k", "must be an integer, got '2'")


def test_range_checks_gt_before_ge_and_le_inclusive():
    assert require_range(1, "x", gt=0, ge=1e-6, le=1) == 1.0
    assert require_range(0.5, "x", le=0.5) == 0.5 and require_range(-7, "x") == -7.0
    assert require_range(1e-6, "x", ge=1e-6) == 1e-6
    assert error_of(require_range, 0, "x", gt=0) == ("x", "must be > 0, got 0.0")
    assert error_of(require_range, -3, "x", gt=0, ge=1e-6) == ("x", "must be > 0, got -3.0")
    assert error_of(require_range, 1e-9, "x", gt=0, ge=1e-6) == ("x", "must be >= 1e-06, got 1e-09")
    assert error_of(require_range, 1.5, "x", le=1) == ("x", "must be <= 1, got 1.5")
    assert error_of(require_range, "s", "x", gt=0) == ("x", "must be a number, got 's'")


def test_vec2_names_the_component_and_the_bound():
    assert require_vec2([1, -2.5], "p") == (1.0, -2.5)
    assert require_vec2((3, 4), "p", bound=4) == (3.0, 4.0)
    assert require_vec2([-4, 0], "p", bound=4) == (-4.0, 0.0)
    assert error_of(require_vec2, [1], "p") == ("p", "must be a list of 2 numbers, got [1]")
    assert error_of(require_vec2, [1, 2, 3], "p") == ("p", "must be a list of 2 numbers, got [1, 2, 3]")
    assert error_of(require_vec2, "ab", "p") == ("p", "must be a list of 2 numbers, got 'ab'")
    assert error_of(require_vec2, list(range(12)), "p") == ("p", "must be a list of 2 numbers, got list")
    assert error_of(require_vec2, [0, "y"], "p") == ("p[1]", "must be a number, got 'y'")
    assert error_of(require_vec2, ["x", 0], "p") == ("p[0]", "must be a number, got 'x'")
    assert error_of(require_vec2, [0, 4.5], "p", bound=4) == ("p[1]", "must be in [-4, 4], got 4.5")
    assert error_of(require_vec2, [-5, 0], "p", bound=4) == ("p[0]", "must be in [-4, 4], got -5.0")


def test_mapping_names_unknown_and_missing_keys_with_their_path():
    d = {"a": 1, "b": 2}
    assert require_mapping(d, "f", ("a",), ("b",)) is d
    assert require_mapping(d, "f", ("a",)) is d  # optional None: extra keys allowed
    assert error_of(require_mapping, [1], "f", ("a",)) == ("f", "must be an object, got list")
    assert error_of(require_mapping, 3, "", ("a",)) == ("<root>", "must be an object, got int")
    assert error_of(require_mapping, d, "f", ("a",), ()) == ("f.b", "unknown key (allowed: a)")
    assert error_of(require_mapping, d, "", ("a",), ("c", "d")) == ("b", "unknown key (allowed: a, c, d)")
    assert error_of(require_mapping, {1: 0}, "f", (), ("a",)) == ("f.1", "unknown key (allowed: a)")
    assert error_of(require_mapping, {"x y": 0}, "", ("a",), ()) == ("x y", "unknown key (allowed: a)")
    key = Decimal("1.5")  # a key that is not a string is named by its repr, not its str
    assert error_of(require_mapping, {key: 0}, "f", (), ()) == ("f.Decimal('1.5')", "unknown key (allowed: )")
    assert error_of(require_mapping, {"a": 1}, "f", ("a", "c")) == ("f.c", "is required")
    assert error_of(require_mapping, {}, "", ("a",), ()) == ("a", "is required")


def test_list_accepts_lists_and_tuples_only():
    assert require_list((1, 2), "l") == [1, 2] and require_list([], "l") == []
    assert error_of(require_list, {"a": 1}, "l") == ("l", "must be a list, got dict")
    assert error_of(require_list, "ab", "l") == ("l", "must be a list, got str")


def test_short_keeps_error_lines_short():
    assert _short([1, 2]) == "[1, 2]" and _short("x" * 60) == repr("x" * 60)[:57] + "..."
    assert _short("x" * 58) == repr("x" * 58)  # 60 characters with the quotes: kept whole
    assert _short(list(range(9))) == repr(list(range(9))) and _short(list(range(10))) == "list"
    assert _short(tuple(range(10))) == "tuple" and _short(dict.fromkeys(range(10))) == "dict"
    assert _short("y" * 40, limit=10) == "'yyyyyy..."
    assert _short(7) == "7"


def test_error_message_is_field_colon_reason_and_moved_names_resolve():
    import dualgraph.physics.errors as errors
    import dualgraph.physics.jsonio as jsonio

    e = ValidationError("tasks[1].data", "must be > 0, got -3.0")
    assert str(e) == "tasks[1].data: must be > 0, got -3.0" and isinstance(e, ValueError)
    assert errors.require_vec2 is require_vec2 and errors.require_list is require_list
    assert errors.read_json is jsonio.read_json and errors.MAX_JSON_DEPTH == jsonio.MAX_JSON_DEPTH
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        errors.nothing  # noqa: B018
