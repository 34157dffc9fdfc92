"""The executed copies in notebooks/executed/ (``teaching.execute_chapters``) are copies of the chapters
as they are: each copy's code cells equal its chapter's, and its outputs show no graded function's code
before the cell that asks for it (the copies are read with their outputs)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from wdail_np.teaching.execute_chapters import cells, code_cells, is_current, main

from test_ask_before_tell import TASKS, told_before_asked  # the same check, on the copies with their outputs

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
EXECUTED = NOTEBOOKS / "executed"
COPIES = sorted(EXECUTED.glob("*.ipynb"))


def _with_outputs(path: Path) -> list[tuple[str, str, str]]:
    """(where, kind, text) of a copy's cells, a code cell's text followed by its text outputs."""
    cells = []
    for i, c in enumerate(json.loads(path.read_text(encoding="utf-8"))["cells"]):
        text = "".join(c["source"])
        for o in c.get("outputs", []):
            text += "\n" + "".join(o.get("text", "")) + "".join(o.get("data", {}).get("text/plain", ""))
        cells.append((f"{path.name} cell {i}", c["cell_type"], text))
    return cells


@pytest.mark.parametrize("copy", COPIES, ids=[p.name for p in COPIES])
def test_an_executed_copy_has_its_chapters_code_and_tells_nothing_early(copy):
    chapter = NOTEBOOKS / copy.name
    assert chapter.exists(), f"{copy.name} is the copy of no chapter"
    nb = json.loads(copy.read_text(encoding="utf-8"))
    assert code_cells(nb) == code_cells(json.loads(chapter.read_text(encoding="utf-8"))), (
        f"{copy.name}: its code cells differ from the chapter's; run python -m wdail_np.teaching.execute_chapters "
        f"--chapters {copy.name[:2]} again")
    assert cells(nb) == cells(json.loads(chapter.read_text(encoding="utf-8"))), f"{copy.name}: its text differs from the chapter's"
    assert nb["metadata"]["wdail_np"]["mode"] in ("fast", "full")
    assert any(c.get("outputs") for c in nb["cells"] if c["cell_type"] == "code"), f"{copy.name} has no outputs"
    read = _with_outputs(copy)
    for name in TASKS:
        assert not told_before_asked(read, name), (copy.name, name, told_before_asked(read, name)[:3])


def test_every_chapter_has_a_copy_once_there_are_copies():
    if COPIES:
        missing = sorted({p.name for p in NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")} - {p.name for p in COPIES})
        assert not missing, f"chapters without an executed copy: {missing}"


def test_a_copy_of_other_code_is_not_current(tmp_path):
    chapter = tmp_path / "01_x.ipynb"
    nb = {"cells": [{"cell_type": "code", "source": ["x = 1\n"], "outputs": []}], "metadata": {}}
    chapter.write_text(json.dumps(nb), encoding="utf-8")
    copy = tmp_path / "copy.ipynb"
    assert not is_current(copy, chapter, "fast")
    copy.write_text(json.dumps({**nb, "metadata": {"wdail_np": {"mode": "fast"}}}), encoding="utf-8")
    assert is_current(copy, chapter, "fast") and not is_current(copy, chapter, "full")
    nb["cells"].append({"cell_type": "markdown", "source": ["a new paragraph"]})
    chapter.write_text(json.dumps(nb), encoding="utf-8")
    assert not is_current(copy, chapter, "fast")
    nb["cells"] = nb["cells"][:1]
    nb["cells"][0]["source"] = ["x = 2\n"]
    chapter.write_text(json.dumps(nb), encoding="utf-8")
    assert not is_current(copy, chapter, "fast")


def test_an_unknown_chapter_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["--fast", "--chapters", "42"])
    assert "no chapter 42" in capsys.readouterr().err


MACHINE_PATH = r"(?<![\w.<])/(?:work|home|root|Users|tmp|var/folders)/[\w.-]"
"""An absolute path of the machine that made a copy (its checkout, a home, the temporary folder)."""


@pytest.mark.parametrize("copy", COPIES, ids=[p.name for p in COPIES])
def test_an_executed_copy_names_no_folder_of_the_machine_that_made_it(copy):
    import re
    leaks = [(where, m) for where, kind, text in _with_outputs(copy) if kind == "code"
             for m in re.findall(MACHINE_PATH + r"\S*", text)]
    assert not leaks, f"{copy.name}: absolute paths in its outputs (execute_chapters.portable_outputs): {leaks[:3]}"


def test_portable_outputs_makes_paths_relative_to_the_repository_and_hides_the_temporary_folder(tmp_path):
    from wdail_np.teaching.execute_chapters import portable_outputs
    nb = {"cells": [{"cell_type": "code", "source": "", "outputs": [
        {"output_type": "stream", "text": ["read /repo/wdail_np/data/Hopper-v5.npz\n", "wrote /scratch/wdail_np_ch07_x1/run\n"]},
        {"output_type": "execute_result", "data": {"text/plain": "'/repo/wdail_np/results'", "image/png": "/repo/x"}}]}]}
    portable_outputs(nb, Path("/repo"), "/scratch")
    out = nb["cells"][0]["outputs"]
    assert out[0]["text"] == ["read wdail_np/data/Hopper-v5.npz\n", "wrote <temporary folder>/run\n"]
    assert out[1]["data"] == {"text/plain": "'wdail_np/results'", "image/png": "/repo/x"}  # images untouched


LOG_LINES = 20
"""At most this many per-iteration progress lines ("it 12 | ...") in one cell's output of a copy (chapter 09 runs four trainings in one cell)."""


@pytest.mark.parametrize("copy", COPIES, ids=[p.name for p in COPIES])
def test_an_executed_copy_reads_well_on_the_web(copy):
    """No placeholder message about a missing workspace, no note meant for the command line, and no
    training log longer than a few lines (the chapters thin them and plot the whole run)."""
    for where, kind, text in _with_outputs(copy):
        if kind != "code":
            continue
        out = text.split("\n", 1)[1] if "\n" in text else ""
        assert "no workspace at" not in out, f"{where}: a placeholder workspace message"
        assert "note: --steps" not in out, f"{where}: a command-line note in a chapter"
        progress = [line for line in out.splitlines() if line.startswith("it ")]
        assert len(progress) <= LOG_LINES, f"{where}: {len(progress)} progress lines"
