"""The README is a landing page, and the documents it links to hold what it leaves out.

- ``README.md``: at most 15 KB, no dates (history lives in the results book's changes section),
  every command in it parses as written (the CLI's parser, pytest's markers and paths), and its
  headline table is the one ``benchmark`` wrote into ``wdail_np/results/robust_default/benchmark.md``;
- the results book (``wdail_np/results/README.md``): its marked blocks are what ``benchmark`` and
  ``report`` write from the committed files, every figure is shown with the command that made it,
  and dates appear only in its "Changes" section;
- every relative link of the README and the documents resolves to a file (and a heading: its
  anchor as GitHub makes it).
"""
from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from wdail_np import cli
from wdail_np.experiments import benchmark as B, report

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BOOK = ROOT / "wdail_np" / "results" / "README.md"
TROUBLE = ROOT / "wdail_np" / "docs" / "troubleshooting.md"
PACKAGE_DOC = ROOT / "wdail_np" / "docs" / "package.md"
TEACHING = ROOT / "wdail_np" / "docs" / "teaching.md"
GRADING = ROOT / "wdail_np" / "teaching" / "homework" / "GRADING.md"
DOCS = (README, BOOK, *sorted((ROOT / "wdail_np" / "docs").glob("*.md")))
DATE = re.compile(r"\b(?:19|20)\d\d-(?:0[1-9]|1[0-2])-(?:0[1-9]|[12]\d|3[01])\b")
MAX_README = 15 * 1024


def text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def test_the_readme_is_a_landing_page():
    size = len(README.read_bytes())
    assert size <= MAX_README, f"README.md is {size} bytes; at most {MAX_README}: details belong in the linked documents"
    headings = re.findall(r"^## (.+)$", text(README), flags=re.M)
    for h in ("Quick start", "Chapters (`notebooks/`)", "Homework", "Commands", "The headline result", "Layout"):
        assert h in headings, h
    assert not DATE.findall(text(README)), "no dates and no history on the landing page"


def test_dates_in_the_results_book_only_in_its_changes_section():
    book = text(BOOK)
    changes = book.index("\n## Changes\n")
    assert DATE.findall(book[changes:]), "the changes section says when"
    assert not DATE.findall(book[:changes]), DATE.findall(book[:changes])
    for doc in (TROUBLE, PACKAGE_DOC, TEACHING):  # the lock message's example time is an output, not history
        assert [d for d in DATE.findall(text(doc)) if d != "2025-01-01"] == [], doc


# ---------------------------------------------------------------------------------------------
# every command of the README runs as written
# ---------------------------------------------------------------------------------------------
def readme_commands() -> list[str]:
    """Every ``python -m ...`` command of the README: code blocks' lines and inline code."""
    t = text(README)
    found = []
    for block in re.findall(r"```bash\n(.*?)```", t, flags=re.S):
        found += [ln.split("  #")[0].strip() for ln in block.splitlines() if ln.strip().startswith("python -m")]
    found += [c.strip() for c in re.findall(r"`(python -m [^`]+)`", t)]
    return sorted(set(found))


PENDING = {"python -m wdail_np grade --dir A B C --csv grades.csv": GRADING}
"""A command documented where another part of the project is still arriving: checked once that
part (the file named) is in the repository."""


def test_the_readme_names_its_commands():
    cmds = readme_commands()
    assert "python -m wdail_np demo" in cmds and "python -m pytest" in cmds
    assert sum(c.startswith("python -m wdail_np") for c in cmds) >= 15


@pytest.mark.parametrize("command", readme_commands())
def test_every_readme_command_parses_as_written(command):
    if command in PENDING and not PENDING[command].exists():
        pytest.skip(f"{PENDING[command].relative_to(ROOT)} is not in the repository yet")
    argv = shlex.split(command)
    assert argv[:2] == ["python", "-m"], command
    if argv[2] == "wdail_np":
        try:
            cli.build_parser().parse_args(argv[3:])
        except SystemExit as e:  # --help exits 0
            assert e.code == 0, f"{command!r} does not parse (exit {e.code})"
        return
    if argv[2].startswith("wdail_np."):  # a module of the package with a command line of its own: --help runs
        r = subprocess.run([sys.executable, "-m", argv[2], *argv[3:], "--help"], capture_output=True, text=True,
                           cwd=ROOT, timeout=120)
        assert r.returncode == 0 and "usage:" in r.stdout, f"{command!r}: {r.stderr[-500:]}"
        return
    assert argv[2] == "pytest", command
    markers = set(re.findall(r'^\s*"(\w+):', text(ROOT / "pyproject.toml"), flags=re.M))
    args = iter(argv[3:])
    for a in args:
        if a == "-m":
            expr = next(args)
            assert set(re.findall(r"\w+", expr)) - {"not", "and", "or"} <= markers, expr
        elif a == "-n":
            assert re.fullmatch(r"\d+|auto", next(args))
        elif not a.startswith("-"):
            assert (ROOT / a.split("::")[0]).exists(), a


def test_the_parse_check_can_fail():
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["demo", "--no-such-flag"])


# ---------------------------------------------------------------------------------------------
# the tables are the ones the commands wrote
# ---------------------------------------------------------------------------------------------
def block(doc: str, name: str) -> str:
    m = re.search(rf"<!-- {name}:start -->\n(.*?)\n<!-- {name}:end -->", doc, flags=re.S)
    assert m, f"no block {name}"
    return m.group(1)


def table_lines(md: str) -> list[str]:
    return [ln for ln in md.splitlines() if ln.startswith("|")]


def committed_benchmark_table() -> list[str]:
    """benchmark.md's first table: the cells' final scores (the fresh-episode, time-to-0.9 and
    comparison tables follow it)."""
    lines = text(ROOT / "wdail_np" / "results" / B.FOLDER / "benchmark.md").splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return lines[start:end]


def test_the_headline_table_is_the_committed_benchmark():
    """README.md's table and the results book's are benchmark.md's (``benchmark --readme README.md
    wdail_np/results/README.md`` writes all three from the same runs)."""
    expected = committed_benchmark_table()
    assert len(expected) == 2 + 6 + 2  # header, the six cells, the two pooled rows
    assert block(text(README), "benchmark").splitlines() == expected
    assert block(text(BOOK), "benchmark").splitlines() == expected


def test_the_results_books_claims_blocks_are_what_report_writes():
    md = text(ROOT / "wdail_np" / "results" / "claims.md")
    book = text(BOOK)
    for name, make in report.README_BLOCKS.items():
        assert block(book, name) == make(md), f"block {name}: run python -m wdail_np report --readme wdail_np/results/README.md"


def test_benchmark_fills_the_readme_and_the_book_in_one_command(tmp_path):
    """The headline table and the book's blocks from one ``--readme`` with two files."""
    readme, book = tmp_path / "README.md", tmp_path / "book.md"
    readme.write_text("top\n<!-- benchmark:start -->\nold\n<!-- benchmark:end -->\n")
    book.write_text("<!-- benchmark_done:start -->\n<!-- benchmark_done:end -->\n<!-- benchmark:start -->\nold\n"
                    "<!-- benchmark:end -->\n<!-- demo_seeds:start -->\n<!-- demo_seeds:end -->\n")
    root = tmp_path / "results"
    lines = []
    assert B.benchmark_main(str(root), readme=[str(readme), str(book)], log=lines.append) == 0
    assert block(readme.read_text(), "benchmark") == block(book.read_text(), "benchmark") != "old"
    assert "runs are done" in block(book.read_text(), "benchmark_done")
    assert [ln.split(":")[0] for ln in lines if ln.startswith("filled")] == [f"filled {readme}", f"filled {book}"]


def test_every_figure_of_the_book_comes_with_its_command():
    lines = text(BOOK).splitlines()
    figures = [i for i, ln in enumerate(lines) if ln.startswith("![")]
    assert len(figures) >= 10
    for i in figures:
        before = [ln for ln in lines[max(0, i - 30):i] if ln.strip() and not ln.startswith("![")]
        assert before and "`python -m wdail_np " in before[-1], f"{lines[i]}: say which command made it"
        assert (BOOK.parent / re.search(r"\]\(([^)]+)\)", lines[i]).group(1)).is_file(), lines[i]


# ---------------------------------------------------------------------------------------------
# links
# ---------------------------------------------------------------------------------------------
def _anchors(path: Path) -> set[str]:
    """The anchors GitHub gives the headings of a Markdown file: lower case, every character but
    letters, digits, ``-``, ``_`` and spaces dropped, spaces as ``-``, a repeated one numbered
    (``-1``, ``-2``, ...); lines of fenced code blocks are no headings."""
    prose = re.sub(r"^```.*?^```", "", text(path), flags=re.M | re.S)
    anchors: set[str] = set()
    for h in re.findall(r"^#{1,6} (.+?)#*$", prose, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
        n = 0
        while (slug if n == 0 else f"{slug}-{n}") in anchors:
            n += 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


PENDING_ANCHORS: set[str] = set()
"""Links to a section another part of the project is still adding: checked once that heading is in
its file."""


def broken_links(doc: Path) -> list[str]:
    """The relative links of ``doc`` that name no file, or a heading its file does not have."""
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text(doc)):
        if re.match(r"https?://", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if path and dest == GRADING and not GRADING.exists():
            continue  # the gradebook's guide arrives with the gradebook (PENDING above)
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            pending = dest.is_relative_to(ROOT) and f"{dest.relative_to(ROOT).as_posix()}#{anchor}" in PENDING_ANCHORS
            if not pending:
                broken.append(target)
    return broken


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_every_relative_link_resolves(doc):
    assert not broken_links(doc)


def test_the_link_check_can_fail(tmp_path):
    """A missing file, a missing heading, and a heading only inside a code block are broken; a
    heading's anchor (punctuation dropped, a repeat numbered) and another file's heading are not."""
    (tmp_path / "other.md").write_text("# Other: the `one` (really)\n")
    doc = tmp_path / "doc.md"
    doc.write_text("## The default: standardised D\n## Twice\n## Twice\n```bash\n# in code\n```\n"
                   "[a](#the-default-standardised-d) [b](#twice-1) [c](other.md#other-the-one-really) "
                   "[d](#no-such-heading) [e](missing.md) [f](other.md#nope) [g](#in-code) [h](https://x.org/#y)\n")
    assert broken_links(doc) == ["#no-such-heading", "missing.md", "other.md#nope", "#in-code"]


def test_the_troubleshooting_document_groups_the_messages_by_command():
    t = text(TROUBLE)
    sections = re.findall(r"^## (.+)$", t, flags=re.M)
    for command in ("train", "evaluate", "plot", "sweep", "expert", "report", "benchmark"):
        assert any(f"`{command}" in s for s in sections), command
    assert len(re.findall(r"^\| `", t, flags=re.M)) >= 70  # every message, each with what to do
    assert "pip install 'wdail_np[notebooks]'" in t and "could not put the new run in place" in t


CHAPTER_TIMES = ROOT / "wdail_np" / "results" / "chapter_times.json"
CHAPTER_ROW = re.compile(r"^\| \[(\d\d) [^]]*\]\(notebooks/(\d\d_\w+\.ipynb)\)[^|]*\| ([^|]+) \|", re.M)


def wait_text(cpu_seconds: float) -> str:
    """How the README's chapter table shows a chapter's CPU time: seconds below a minute, else
    minutes to one decimal."""
    return f"{cpu_seconds:.0f} s" if cpu_seconds < 60 else f"{cpu_seconds / 60:.1f} min"


def chapter_waits(readme: str) -> dict[str, str]:
    return {name: wait.strip() for _, name, wait in CHAPTER_ROW.findall(readme)}


def test_the_chapter_waits_are_the_measured_ones():
    """The "wait" column is each chapter's CPU time in ``chapter_times.json`` (written by
    ``python -m wdail_np.teaching.chapter_times``), for every chapter notebook."""
    import json
    measured = json.loads(CHAPTER_TIMES.read_text(encoding="utf-8"))["chapters"]
    shown = chapter_waits(text(README))
    chapters = sorted(p.name for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    assert sorted(shown) == chapters and sorted(measured) == chapters
    assert shown == {name: wait_text(measured[name]["cpu_seconds"]) for name in chapters}


def test_the_chapters_total_in_the_teaching_guide_is_the_measured_one():
    """teaching.md's total ("All ten take N min in all") is the sum of the chapters' CPU times in
    ``chapter_times.json``, and its range of how much longer the wall times are is theirs."""
    import json
    measured = json.loads(CHAPTER_TIMES.read_text(encoding="utf-8"))["chapters"].values()
    guide = " ".join(text(TEACHING).split())
    total = re.search(r"All (\w+) take ([\d.]+) min in all", guide)
    assert total, "teaching.md states the chapters' total"
    assert total.group(1) == "ten" and len(measured) == 10
    assert total.group(2) == f"{sum(c['cpu_seconds'] for c in measured) / 60:.1f}", total.group(0)
    longer = re.search(r"are (\d+)–(\d+) % longer", guide)
    extra = [round(100 * (c["wall_seconds"] / c["cpu_seconds"] - 1)) for c in measured]
    assert longer and (int(longer.group(1)), int(longer.group(2))) == (min(extra), max(extra)), (longer, extra)


def test_the_chapter_wait_check_can_fail():
    row = ("| [07 WDAIL](notebooks/07_wdail.ipynb): Algorithm 1 line by line | 4.5 min | available |\n"
           "| [05 Experts](notebooks/05_experts.ipynb): data | 42 s | available |\n")
    assert chapter_waits(row) == {"07_wdail.ipynb": "4.5 min", "05_experts.ipynb": "42 s"}
    assert wait_text(267.0) == "4.5 min" != wait_text(381.0) and wait_text(42.3) == "42 s"
