"""Offline parser on hostile input (issue 12, classes 2 and 9): clear errors, linear time, same results."""

from __future__ import annotations

import re
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph.language import parse_text
from dualgraph.language.parser import _split_head, _tokens
from dualgraph.physics.errors import ValidationError

# The patterns of the earlier (backtracking, quadratic) parser: the reference for the linear one.
_NUM = r"-?\d+(?:\.\d+)?"
OLD_HEAD = re.compile(
    rf"^(?:(?P<then>then)\b\s*,?\s*)?(?P<head>.*?)\s*\bat\s*\(\s*(?P<x>{_NUM})\s*,\s*(?P<y>{_NUM})\s*\)(?P<rest>.*)$",
    re.IGNORECASE | re.DOTALL,
)
OLD_TOKEN = re.compile(rf"{_NUM}(?![\w.])|[A-Za-z_][\w\-/]*|,|\S")

# Inputs that took quadratic time before (20,000 characters: 11-16 s; 40,000: 47 s), at 200,000 characters.
N = 200_000
QUADRATIC_BEFORE = {
    "spaces between a name and a word": "A" + " " * N + "x",
    "a digit run before a letter": "A at (1, 2) " + "1" * N + "x",
    "digits and dots": "A at (1, 2) " + "1.1" * (N // 3) + ".",
    "many words, no 'at'": "x " * (N // 2) + "y",
    "'at' without coordinates": "at " * (N // 3),
    "'at (' and spaces": "A at (" + " " * N,
    "a long 'after' list": "A at (1, 2) after " + "B, " * (N // 3),
    "nested parentheses": "A at (1, 2) " + "(" * N,
    "a huge coordinate": "A at (" + "1" * N + ", 2)",
}

WORDS = ["then", "at", "AT", "after", "and", "radius", "data", "A", "B_1", "c-2", "x/y", "Mbit", "s"]
PIECES = st.sampled_from([*WORDS, " ", "  ", ",", "(", ")", ".", "-", "1", "23", "4.5", "٣", "_", "é", "\t"])
CLAUSE = st.lists(PIECES, max_size=14).map("".join)


@settings(max_examples=400, deadline=None)
@given(CLAUSE)
def test_head_split_matches_the_backtracking_pattern(clause):
    old = OLD_HEAD.match(clause)
    new = _split_head(clause)
    if old is None:
        assert new is None
    else:
        assert new == (old["then"] is not None, old["head"].split(), old["x"], old["y"], old["rest"])


@settings(max_examples=400, deadline=None)
@given(CLAUSE)
def test_tokens_match_the_backtracking_tokenizer(rest):
    assert _tokens(rest) == OLD_TOKEN.findall(rest)


@pytest.mark.parametrize("text", list(QUADRATIC_BEFORE.values()), ids=list(QUADRATIC_BEFORE))
def test_inputs_that_were_quadratic_end_quickly_in_one_short_error(text):
    t0 = time.perf_counter()
    with pytest.raises(ValidationError) as e:
        parse_text(text)
    # generous: about 0.01 s here, and 5 x more input than the 47 s case before
    assert time.perf_counter() - t0 < 5.0
    assert e.value.field == "text" and len(str(e.value)) < 400  # the clause is quoted cut to 80 characters


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("A at (1, 2) data " + "1" * 5000, "'data' is out of range (5000-character number)"),
        ("A at (1, 2) radius " + "9" * 401, "'radius' is out of range (401-character number)"),
        ("A at (" + "9" * 401 + ", 2)", "the x coordinate is out of range (401-character number)"),
        ("A at (1, -" + "9" * 4301 + ".5)", "the y coordinate is out of range (4304-character number)"),
        ("A at (1, 2) " + "(" * 100_000, "unexpected '('"),
        ("[" * 100_000, "expected '[verb] NAME at (x, y) ...'"),
    ],
)
def test_huge_numbers_and_deep_brackets_are_clear_errors(text, message):
    with pytest.raises(ValidationError) as e:
        parse_text(text)
    assert e.value.field == "text" and message in str(e.value)


def test_long_but_finite_numbers_still_parse():
    g = parse_text("A at (1, 2) data " + "0" * 5000 + "12")
    assert g.tasks[0].data == 12.0
    g = parse_text("A at (1, 2) data " + "1" * 300)
    assert g.tasks[0].data == float(int("1" * 300))


@pytest.mark.parametrize(
    "text",
    ["A at (1, 2) data " + "1" * 5000, "[" * 100_000, "A" + " " * 200_000 + "x"],
    ids=["digits", "deep", "wide"],
)
def test_cli_offline_parser_errors_exit_2_with_one_short_line(capsys, text):
    from dualgraph.app.cli import main

    assert main(["nl2graph", text]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: text: ") and err.count("\n") == 1 and len(err) < 400
