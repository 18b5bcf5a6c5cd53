"""The guarded JSON reader's rules (physics.jsonio), by exact messages: file errors, the size limit, the
UTF-16 refusal, the nesting scan and the overflow message."""

from __future__ import annotations

import builtins
import os

import pytest
from conftest import error_of

from dualgraph.physics import jsonio
from dualgraph.physics.jsonio import MAX_JSON_DEPTH, nesting_depth, parse_json, read_text


@pytest.mark.parametrize(
    "text, depth",
    [("1", 0), ("[1]", 1), ("[[1]]", 2), ('{"a": [{}]}', 3), ('"[[["', 0), ('["[[", "]]"]', 1),
     ('["\\"[[", [1]]', 2), ("[] []", 1), ("[[]][[[]]]", 3), ('{"a": "}}}}"}', 1), ('["\\\\", [[]]]', 3)],
)  # fmt: skip
def test_nesting_depth_counts_brackets_outside_strings(text, depth):
    """Brackets inside strings (escaped quotes included: an escape pair is skipped) do not count; depth
    goes down at each closing bracket."""
    assert nesting_depth(text) == depth


def test_nesting_depth_stops_past_the_limit_and_parse_refuses_deep_text():
    assert nesting_depth("[" * 100, limit=5) == 6
    deep = "[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1)
    reason = f"JSON nested deeper than {MAX_JSON_DEPTH} levels"
    assert error_of(parse_json, deep, "d.json") == ("d.json", reason)
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert nesting_depth(ok) == MAX_JSON_DEPTH and parse_json(ok, "d.json") is not None


def test_syntax_errors_name_line_column_and_the_decoders_reason():
    assert error_of(parse_json, "[1,\n 2,", "s") == ("s", "invalid JSON at line 2 column 4: Expecting value")


@pytest.mark.parametrize(
    "literal, shown",
    [("1e999", "1e999"), ("1" + "0" * 15 + "e999", "1" + "0" * 15 + "e999"),  # 20 characters: whole
     ("1" + "0" * 16 + "e999", "1" + "0" * 16 + "e99..."), ("-" + "9" * 30 + "e999", "-" + "9" * 19 + "...")],
)  # fmt: skip
def test_an_overflowing_number_is_shown_to_20_characters(literal, shown):
    field, reason = error_of(parse_json, f"[{literal}]", "f")
    assert (field, reason) == ("f", f"invalid JSON at line 1 column 2: the number {shown} overflows a float")


def test_file_errors_name_the_file(tmp_path, monkeypatch):
    missing, folder = tmp_path / "missing.json", tmp_path
    assert error_of(read_text, missing) == (str(missing), "no such file")
    assert error_of(read_text, folder) == (str(folder), "is a directory, not a file")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert error_of(read_text, fifo) == (str(fifo), "cannot be read (not a regular file)")
    f = tmp_path / "f.json"
    f.write_text("[]")
    for exc, reason in ((PermissionError(13, "Permission denied"), "permission denied"),
                        (OSError(5, "Input/output error"), "cannot be read (Input/output error)"),
                        (OSError("odd failure"), "cannot be read (odd failure)")):  # fmt: skip

        def failing(*a, exc=exc, **k):
            raise exc

        with monkeypatch.context() as mp:
            mp.setattr(builtins, "open", failing)
            assert error_of(read_text, f) == (str(f), reason)


def test_size_limit_and_encodings(tmp_path):
    f = tmp_path / "f.json"
    f.write_bytes(b"[1, 2, 3]")  # 9 bytes
    assert read_text(f, max_bytes=9) == "[1, 2, 3]"
    assert error_of(read_text, f, max_bytes=8) == (str(f), "larger than 8 bytes")
    assert jsonio.read_json(f) == [1, 2, 3]
    for bom in (b"\xff\xfe", b"\xfe\xff"):
        f.write_bytes(bom + "[]".encode("utf-16-le" if bom == b"\xff\xfe" else "utf-16-be"))
        assert error_of(read_text, f) == (str(f), "is UTF-16 text; save it as UTF-8")
    f.write_bytes(b"\xef\xbb\xbf[7]")
    assert read_text(f) == "[7]"


def test_a_duplicate_key_is_located_past_repeated_strings_of_an_array():
    """The place of a duplicate key is the repeated key of its object: strings of an array (after commas
    as well) are values, never keys, so a repeated array item is no duplicate. '{"x": ["a", "b", "b"],
    "x": 1}': the second "x" at offset 23, line 1 column 24."""
    text = '{"x": ["a", "b", "b"], "x": 1}'
    reason = "invalid JSON at line 1 column 24: duplicate key 'x' in an object"
    assert error_of(parse_json, text, "k") == ("k", reason)


@pytest.mark.parametrize("text", ["[1e999\u0669]", "[1e999\u0669], 1e999", '[1e999\u0669, {}"a"]'])
def test_a_number_followed_by_a_non_ascii_digit_is_located_where_the_decoder_reads_it(text):
    """The place scan reads numbers as the decoder does, ASCII digits only: in "[1e999" followed by an
    Arabic-Indic digit the decoder reads the number 1e999 at offset 1 (line 1, column 2), and so does the
    scan — also when a second 1e999 or a string after a closed object follows (the scan must stop at the
    first)."""
    reason = "invalid JSON at line 1 column 2: the number 1e999 overflows a float"
    assert error_of(parse_json, text, "t") == ("t", reason)
