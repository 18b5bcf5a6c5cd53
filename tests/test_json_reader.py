"""The strict JSON reader (dualgraph.physics.jsonio): every error in the text names its line and column."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph.physics import jsonio, validation
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.jsonio import parse_json, read_json


def _where(text: str) -> str:
    with pytest.raises(ValidationError) as e:
        parse_json(text, "f.json")
    return str(e.value)


@pytest.mark.parametrize(
    ("text", "line", "column", "reason"),
    [
        ("[NaN]", 1, 2, "NaN is not JSON"),
        ('{"a": 1,\n "b": [2, Infinity]}', 2, 11, "Infinity is not JSON"),
        ('{\n  "a": [1, 2,\n   -Infinity]}', 3, 4, "-Infinity is not JSON"),
        ('{"NaN": "Infinity", "x": NaN}', 1, 26, "NaN is not JSON"),  # the words inside strings are data
        ("[1,\n\n  1e999]", 3, 3, "overflows a float"),
        ("[0, " + "7" * 401 + "]", 1, 5, "an integer of 401 digits"),
        ("\n[NaN]", 2, 2, "NaN is not JSON"),  # a newline as the first character counts
        ("\n\n  [1, NaN]", 3, 7, "NaN is not JSON"),
    ],
)
def test_non_finite_and_oversized_numbers_name_line_and_column(text, line, column, reason):
    msg = _where(text)
    assert msg.startswith(f"f.json: invalid JSON at line {line} column {column}: "), msg
    assert reason in msg


@pytest.mark.parametrize(
    ("text", "line", "column", "key"),
    [
        ('{"a": 1, "a": 2}', 1, 10, "a"),
        ('{\n  "a": 1,\n  "b": 2,\n  "a": 3\n}', 4, 3, "a"),
        # the inner object closes first, so its repeat is the one reported
        ('{"a": 1, "b": {"c": 1, "c": 2}, "a": 3}', 1, 24, "c"),
        # a string value equal to a key is not a key; an escaped key equals its plain spelling
        ('{"v": "k", "k\\u0061": 1, "ka": 2}', 1, 26, "ka"),
        ('[{"a": {}, "b": [{"a": 0}], "a": 1}]', 1, 29, "a"),
        # strings in an array are values, not keys: a repeated one is no duplicate
        ('{"k": ["x", "x"], "d": 1, "d": 2}', 1, 27, "d"),
        ('[["y", "y"], {"e": ["z", "z"], "e": 0}]', 1, 32, "e"),
    ],
)
def test_duplicate_keys_name_line_and_column(text, line, column, key):
    msg = _where(text)
    assert msg == f"f.json: invalid JSON at line {line} column {column}: duplicate key {key!r} in an object"


def test_a_file_error_names_the_file_and_the_place(tmp_path):
    f = tmp_path / "s.json"
    f.write_text('\ufeff{"uavs": [],\n "uavs": []}', encoding="utf-8")  # a BOM does not shift the column
    with pytest.raises(
        ValidationError, match=r"s\.json: invalid JSON at line 2 column 2: duplicate key 'uavs'"
    ):
        read_json(f)


@settings(max_examples=40, deadline=None)
@given(
    st.dictionaries(st.text(max_size=4), st.integers() | st.text(max_size=4), min_size=1, max_size=5),
    st.integers(0, 3),
)
def test_the_reported_place_is_where_the_repeated_key_is_written(d, indent):
    key = next(iter(d))
    text = json.dumps(d, indent=indent or None)
    text = text[:-1].rstrip() + ", " + json.dumps(key) + ": 0}"
    msg = _where(text)
    line, column = (int(x) for x in msg.split("at line ")[1].split(": ")[0].split(" column "))
    offset = sum(len(s) + 1 for s in text.split("\n")[: line - 1]) + column - 1
    value, _ = json.decoder.scanstring(text, offset + 1)
    assert text[offset] == '"' and value == key


def test_the_moved_names_are_still_importable_from_errors():
    from dualgraph.physics import errors
    from dualgraph.physics.errors import MAX_JSON_DEPTH, require_int
    from dualgraph.physics.errors import parse_json as old_parse_json

    assert old_parse_json is jsonio.parse_json and MAX_JSON_DEPTH == jsonio.MAX_JSON_DEPTH
    assert require_int is validation.require_int
    with pytest.raises(AttributeError, match="no attribute 'parse_jsn'"):
        errors.parse_jsn  # noqa: B018
