"""Every code example of README.md and docs/ runs, and prints what the page shows.

- A fenced ```python block is a doctest (``>>>`` prompts, the expected output below them); the blocks of one
  page share their names, in page order, and run from the repository root. A block that is not a doctest
  fails the check below, so no Python example goes untested.
- A fenced ```console block holds ``$ python -m dualgraph ...`` commands, each followed by its expected
  output (stdout and stderr); both are compared as doctests are (``...`` matches anything, whitespace runs
  are equal). The commands of a page run in one fresh folder, in page order.
- A block right after a line ``<!-- doctest: slow -->`` runs only with ``-m slow`` (with the rest of its
  page).
"""

from __future__ import annotations

import doctest
import io
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```(?P<info>[^\n`]*)\n(?P<body>.*?)^```[ \t]*$", re.M | re.S)
SLOW = "<!-- doctest: slow -->"
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
# a long decision's progress lines on stderr (``heft: 1 of 2 tasks placed (2.1 s)``) depend on the machine's
# speed (and on a first call compiling the batch evaluator), so the pages do not show them
PROGRESS = re.compile(r"^\w+: \d+ of \d+ tasks placed \([\d.]+ s\)\n", re.M)


@dataclass(frozen=True)
class Block:
    page: Path
    lang: str
    body: str
    line: int  # 1-based line of the first body line
    slow: bool


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of a page (at the start of a line)."""
    text = page.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
        line = text.count("\n", 0, m.start("body")) + 1
        lang = m.group("info").strip().split(" ")[0]
        out.append(Block(page, lang, m.group("body"), line, before == SLOW))
    return out


def _rel(page: Path) -> str:
    return str(page.relative_to(ROOT))


def _pages_with(lang: str) -> list[Path]:
    return [p for p in PAGES if p.exists() and any(b.lang == lang for b in blocks(p))]


def _params(lang: str) -> list:
    out = []
    for p in _pages_with(lang):
        out.append(pytest.param(p, False, id=_rel(p)))
        if any(b.slow for b in blocks(p) if b.lang == lang):
            out.append(pytest.param(p, True, id=f"{_rel(p)}-slow", marks=pytest.mark.slow))
    return out


def test_every_python_example_is_a_doctest():
    loose = [f"{_rel(b.page)}:{b.line}" for p in PAGES if p.exists() for b in blocks(p)
             if b.lang in ("python", "py", "pycon") and ">>>" not in b.body]  # fmt: skip
    assert not loose, f"Python blocks without >>> (not checked): {loose}"
    assert _pages_with("python"), "no doctest found: the block pattern is broken"


@pytest.mark.parametrize(("page", "with_slow"), _params("python"))
def test_python_examples_print_what_the_page_shows(page, with_slow, monkeypatch):
    monkeypatch.chdir(ROOT)  # examples name repository files (checkpoints/default.pt)
    parser, globs = doctest.DocTestParser(), {"__name__": "__docs__"}
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report = io.StringIO()
    ran = 0
    for b in blocks(page):
        if b.lang != "python" or (b.slow and not with_slow):
            continue
        test = parser.get_doctest(b.body, globs, f"{_rel(page)}:{b.line}", str(page), b.line - 1)
        result = runner.run(test, out=report.write, clear_globs=False)
        globs = test.globs  # a DocTest copies its globals: hand this block's names to the next one
        ran += result.attempted
    assert ran > 0
    assert runner.failures == 0, report.getvalue()[-6000:]


def _commands(body: str) -> list[tuple[str, str]]:
    """``[(command, expected output)]`` of a console block (``$ `` starts a command)."""
    out: list[tuple[str, list[str]]] = []
    for ln in body.splitlines():
        if ln.startswith("$ "):
            out.append((ln[2:], []))
        elif out:
            out[-1][1].append(ln)
    return [(c, "\n".join(o).strip() + "\n") for c, o in out]


@pytest.mark.parametrize(("page", "with_slow"), _params("console"))
def test_console_examples_print_what_the_page_shows(page, with_slow, tmp_path):
    checker = doctest.OutputChecker()  # the page's commands share one fresh folder, in page order
    ran = 0
    for b in blocks(page):
        if b.lang != "console" or (b.slow and not with_slow):
            continue
        for cmd, want in _commands(b.body):
            where = f"{_rel(page)}:{b.line}"
            assert cmd.startswith(("python -m dualgraph ", "python scripts/")), f"{where}: {cmd}"
            full = sys.executable + cmd[len("python") :].replace(" scripts/", f" {ROOT / 'scripts'}/", 1)
            p = subprocess.run(full, shell=True, capture_output=True, text=True, cwd=tmp_path, timeout=300)
            got = (p.stdout + PROGRESS.sub("", p.stderr)).strip() + "\n"
            assert checker.check_output(want, got, FLAGS), (
                f"{where}: $ {cmd}\n--- page\n{want}--- printed\n{got}"
            )
            ran += 1
    assert ran > 0


def test_pages_name_no_file_outside_the_repository():
    for page in PAGES + [ROOT / "mkdocs.yml"]:
        text = page.read_text(encoding="utf-8")
        for bad in ("../shared", "DESIGN.md", "/work/", "paper/dual-graph"):
            assert bad not in text, f"{_rel(page)} names {bad!r}"


def test_readme_is_short_and_its_links_exist():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert links
    missing = [t for t in links if "://" not in t and not (ROOT / t).exists()]
    assert not missing, missing


def test_design_page_cites_the_paper_by_its_arxiv_id():
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    assert "arXiv:2607.04255" in text
    labels = ("eqTaskComplexity", "eqResidualDistribution", "eqTaskFinishTimeSystemEn", "eqTerminalReward")
    assert all(label in text for label in labels)


def test_block_reader_finds_languages_lines_and_slow_marks(tmp_path):
    page = tmp_path / "p.md"
    text = "text\n\n```python\n>>> 1 + 1\n2\n```\n\n<!-- doctest: slow -->\n```console\n$ python -m x\n```\n"
    page.write_text(text)
    found = blocks(page)
    assert [(b.lang, b.line, b.slow) for b in found] == [("python", 4, False), ("console", 10, True)]
    assert _commands(found[1].body) == [("python -m x", "\n")]
