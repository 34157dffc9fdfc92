"""Every way the default run departs from the paper's Algorithm 1 is a comment "departure <key>: ..."
in ``imitation/wdail.py`` and a row of notes §2.4; the two lists are the same, key by key."""
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CODE = os.path.join(ROOT, "wdail_np", "imitation", "wdail.py")
NOTES = os.path.join(ROOT, "notebooks", "00_notes_on_the_paper.md")


def code_keys(text: str) -> list[str]:
    return re.findall(r"#\s*departure ([a-z0-9-]+):", text)


def notes_keys(text: str) -> list[str]:
    start = text.index("### 2.4 ")
    section = text[start:text.index("\n## ", start)]
    return re.findall(r"^\| `([a-z0-9-]+)` \|", section, flags=re.M)


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def test_the_code_and_the_notes_list_the_same_departures():
    in_code, in_notes = code_keys(read(CODE)), notes_keys(read(NOTES))
    assert len(in_code) >= 15, in_code
    assert len(set(in_code)) == len(in_code), f"a key twice in the code: {in_code}"
    assert len(set(in_notes)) == len(in_notes), f"a key twice in the notes: {in_notes}"
    assert set(in_code) == set(in_notes), (f"only in wdail.py: {sorted(set(in_code) - set(in_notes))}; "
                                           f"only in notes §2.4: {sorted(set(in_notes) - set(in_code))}")


@pytest.mark.parametrize("code, notes, fails", [
    ("# departure a-b: x\n# departure c: y", "### 2.4 T\n| `a-b` | x |\n| `c` | y |\n## 3.", False),
    ("# departure a-b: x\n# departure c: y", "### 2.4 T\n| `a-b` | x |\n## 3.", True),
    ("# departure a-b: x", "### 2.4 T\n| `a-b` | x |\n| `d` | y |\n## 3.", True),
])
def test_the_comparison_can_fail(code, notes, fails):
    assert (set(code_keys(code)) != set(notes_keys(notes))) == fails
