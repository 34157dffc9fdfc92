"""The chapter timer (``teaching.chapter_times``): it refuses fast mode, measures a notebook in a
fresh kernel and skips chapters already in its file."""
from __future__ import annotations

import json

import nbformat
import pytest

from wdail_np.teaching import chapter_times


def test_it_refuses_fast_mode(monkeypatch, capsys):
    monkeypatch.setenv("WDAIL_FAST", "1")
    with pytest.raises(SystemExit):
        chapter_times.main(["--out", "unused.json"])
    assert "unset WDAIL_FAST" in capsys.readouterr().err


@pytest.mark.slow
def test_it_times_a_notebook_and_skips_what_is_measured(tmp_path, monkeypatch):
    nb_dir = tmp_path / "notebooks"
    nb_dir.mkdir()
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import time\nt = time.process_time()\n"
                                                                    "while time.process_time() - t < 0.5: pass")])
    nbformat.write(nb, nb_dir / "01_busy.ipynb")
    monkeypatch.delenv("WDAIL_FAST", raising=False)
    monkeypatch.setattr(chapter_times, "NOTEBOOKS", nb_dir)
    out = tmp_path / "times.json"
    assert chapter_times.main(["--out", str(out)]) == 0
    t = json.loads(out.read_text())["chapters"]["01_busy.ipynb"]
    assert t["cpu_seconds"] >= 0.5 and t["wall_seconds"] >= 0.5
    before = out.read_text()
    assert chapter_times.main(["--out", str(out)]) == 0
    assert json.loads(out.read_text())["chapters"] == json.loads(before)["chapters"]
