"""Replacing a run folder (``train --overwrite``, ``demo``) is all or nothing, at any failure point.

The swap is driven with rename failures injected at every step (one call failing, one file that
can never be moved), with the process "killed" at every step and the next start repairing it,
and with a file made immutable (``chattr +i``) where the file system allows it. After a failure
the old run is left byte for byte (contents and modification times) with no hidden folder; after
a success the new run is in place whole and the files that are not the run's stay.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from child_process import snapshot
from wdail_np.experiments import runfolder
from wdail_np.experiments.run_files import RUN_FILES
from wdail_np.experiments.runfolder import new_run, recover

OLD = {"config.json": json.dumps({"command": "train", "seed": 0}), "progress.csv": "env_steps\n2048\n",
       "policy.npz": "old policy", "policy_best.npz": "old best", "summary.json": json.dumps({"seed": 0}),
       "checkpoint.npz": "old checkpoint", "learning_curve.png": "old figure"}
MINE = {"train.log": "the sweep's log", "notes.txt": "mine"}
NEW = {"config.json": json.dumps({"command": "train", "seed": 1}), "checkpoint.npz": "new checkpoint"}


def old_run(folder, files=OLD):
    folder.mkdir()
    for name, text in {**files, **MINE}.items():
        (folder / name).write_text(text)
    os.utime(folder / "summary.json", ns=(10**18, 10**18))  # an mtime no rewrite would give back
    return snapshot(folder)


def describe(out):
    return f"output folder {out!r} already holds a run"


def swap(out, new=NEW):
    """``train --overwrite``'s swap: the new run staged, then committed."""
    with new_run(str(out), RUN_FILES, describe, overwrite=True, log=lambda *a: None) as setup:
        for name, text in new.items():
            with open(setup.path(name), "w") as f:
                f.write(text)
        setup.commit()


def assert_new_run(out, new=NEW):
    assert {p.name: p.read_text() for p in out.iterdir()} == {**new, **MINE}


class Failing:
    """``os.replace`` failing on its ``k``-th call (``k`` None: never) or on every call that moves a
    file named ``name``; ``kill`` raises an exception no handler of the swap catches."""

    def __init__(self, k=None, name=None, error=OSError(28, "No space left on device"), kill=False):
        self.k, self.name, self.error, self.kill, self.calls = k, name, error, kill, 0
        self.real = os.replace

    def __call__(self, src, dst, **kw):
        self.calls += 1
        if self.calls == self.k or (self.name is not None and os.path.basename(src) == self.name):
            if self.kill:
                raise Killed()
            raise self.error
        return self.real(src, dst, **kw)


class Killed(BaseException):
    """Stands for kill -9: the process stops at this point, nothing after it runs."""


def count_replaces(tmp_path, monkeypatch) -> int:
    out = tmp_path / "count"
    old_run(out)
    counter = Failing()
    monkeypatch.setattr(runfolder.os, "replace", counter)
    swap(out)
    monkeypatch.setattr(runfolder.os, "replace", counter.real)
    assert_new_run(out)
    return counter.calls


def test_the_swap_succeeds_whole_and_keeps_what_is_not_the_run(tmp_path):
    out = tmp_path / "run"
    old_run(out)
    swap(out)
    assert_new_run(out)


def test_a_rename_failing_at_any_step_leaves_the_old_run_byte_for_byte(tmp_path, monkeypatch):
    n = count_replaces(tmp_path, monkeypatch)
    assert n >= len(OLD) + len(NEW)  # the plan, every old file aside, every new one in, the aside folder dropped
    outcomes = []
    for k in range(1, n + 1):
        out = tmp_path / f"run-{k}"
        before = old_run(out)
        failing = Failing(k)
        monkeypatch.setattr(runfolder.os, "replace", failing)
        try:
            swap(out)
        except ValueError as e:
            monkeypatch.setattr(runfolder.os, "replace", failing.real)
            assert str(out) in str(e) and "No space left on device" in str(e) and "old run is kept" in str(e), e
            assert snapshot(out) == before, f"failure at rename {k}"
            assert sorted(os.listdir(out)) == sorted({**OLD, **MINE}), f"failure at rename {k}: litter"
            outcomes.append("kept")
        else:
            monkeypatch.setattr(runfolder.os, "replace", failing.real)
            assert_new_run(out)  # the last rename only drops the old files: the new run is whole
            outcomes.append("new")
    assert outcomes[:-1] == ["kept"] * (n - 1) and outcomes[-1] == "new", outcomes
    # the test can fail: the swap as it was deleted a file it had not yet set aside, and one bad
    # rename half way left the folder half moved (some old files in the hidden folder)


@pytest.mark.parametrize("name", sorted(OLD) + ["new:" + n for n in sorted(NEW)])
def test_a_file_that_can_never_be_moved_is_named_and_the_old_run_kept(tmp_path, monkeypatch, name):
    """One file that no rename can move (immutable, or a file system refusing it), whichever it is:
    an old file to set aside or a new one to move in. Renames of it fail in both directions."""
    out = tmp_path / "run"
    before = old_run(out)
    moving = name.split(":")[-1]
    monkeypatch.setattr(runfolder.os, "replace", Failing(name=moving, error=PermissionError(1, "Operation not permitted")))
    with pytest.raises(ValueError, match="Operation not permitted") as e:
        swap(out)
    monkeypatch.undo()
    assert moving in str(e.value) and "old run is kept as it was" in str(e.value)
    assert snapshot(out) == before
    assert sorted(os.listdir(out)) == sorted({**OLD, **MINE})


def test_an_old_run_without_the_new_runs_files_is_put_back_without_them(tmp_path, monkeypatch):
    """The old run lacks a file the new one brings (a BC run has no checkpoint.npz): undoing the
    swap takes the new file out again, and leaves no stray file beside the old run."""
    old = {k: v for k, v in OLD.items() if k not in ("checkpoint.npz", "policy_best.npz")}
    out = tmp_path / "bc"
    before = old_run(out, old)
    real = os.replace

    def fail_config_in(src, dst, **kw):
        if os.path.basename(src) == "config.json" and runfolder.STAGE_PREFIX in src:
            raise OSError(5, "Input/output error")
        return real(src, dst, **kw)

    monkeypatch.setattr(runfolder.os, "replace", fail_config_in)
    with pytest.raises(ValueError, match="new config.json") as e:
        swap(out)
    monkeypatch.undo()
    assert "Input/output error" in str(e.value)
    assert snapshot(out) == before and not (out / "checkpoint.npz").exists()


@pytest.mark.parametrize("k", range(1, 13))
def test_a_process_killed_at_any_step_of_the_swap_is_repaired_on_the_next_start(tmp_path, monkeypatch, k):
    """kill -9 after k - 1 renames: nothing of the process runs after that. The next start
    (``recover``) leaves the old run byte for byte or the new run whole, nothing in between."""
    n = count_replaces(tmp_path, monkeypatch)
    if k > n:
        pytest.skip(f"the swap makes {n} renames")
    out = tmp_path / "run"
    before = old_run(out)
    failing = Failing(k, kill=True)
    monkeypatch.setattr(runfolder.os, "replace", failing)
    monkeypatch.setattr(runfolder, "settle", lambda *a: None)  # a killed process undoes nothing
    with pytest.raises(Killed):
        swap(out)
    monkeypatch.undo()
    (out / ".wdail_np.lock").unlink(missing_ok=True)  # a dead process's lock (taken over on the next start)
    notes = []
    recover(str(out), RUN_FILES, notes.append)
    names = sorted(os.listdir(out))
    if (out / "config.json").read_text() == NEW["config.json"]:
        assert_new_run(out)
    else:
        assert snapshot(out) == before, (k, notes)
        assert names == sorted({**OLD, **MINE}), (k, notes)
    recover(str(out), RUN_FILES, notes.append)  # repairing twice changes nothing
    assert sorted(os.listdir(out)) == names


def test_a_swap_undone_half_way_is_finished_undoing_on_the_next_start(tmp_path, monkeypatch):
    """Killed while putting the old run back (after a failed rename): the next start completes it."""
    out = tmp_path / "run"
    before = old_run(out)
    n = len(OLD) + 2  # the plan, the old files aside, then the first new file in ...
    calls = {"n": 0}
    real = os.replace

    def fail_then_die(src, dst, **kw):
        calls["n"] += 1
        if calls["n"] == n + 1:
            raise OSError(28, "No space left on device")
        if calls["n"] == n + 3:  # ... while undoing: the new file out, one old file back, then killed
            raise Killed()
        return real(src, dst, **kw)

    monkeypatch.setattr(runfolder.os, "replace", fail_then_die)
    monkeypatch.setattr(runfolder, "_drop", lambda *a: None)
    with pytest.raises(Killed):
        swap(out)
    monkeypatch.undo()
    (out / ".wdail_np.lock").unlink(missing_ok=True)
    recover(str(out), RUN_FILES, lambda *a: None)
    assert snapshot(out) == before and sorted(os.listdir(out)) == sorted({**OLD, **MINE})


def _chattr(flag, path) -> bool:
    try:
        return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0
    except OSError:
        return False


@pytest.mark.parametrize("name", ["summary.json", "config.json", "progress.csv"])
def test_an_immutable_file_of_the_old_run(tmp_path, name):
    """The case as it was met: the old run's summary.json made immutable (chattr +i). The swap had
    moved config.json, policy.npz, policy_best.npz and progress.csv aside and stopped there."""
    out = tmp_path / "run"
    before = old_run(out)
    if not _chattr("+i", out / name):
        pytest.skip("chattr +i is not available here (needs root and a file system with the flag)")
    try:
        try:
            os.rename(out / name, out / (name + ".moved"))
        except PermissionError:
            pass
        else:
            os.rename(out / (name + ".moved"), out / name)
            pytest.skip("this file system lets an immutable file move")
        with pytest.raises(ValueError, match="Operation not permitted") as e:
            swap(out)
        assert os.path.join(str(out), name) in str(e.value) and "old run is kept as it was" in str(e.value)
        assert snapshot(out) == before
        assert sorted(os.listdir(out)) == sorted({**OLD, **MINE})
    finally:
        _chattr("-i", out / name)


def test_the_cli_names_the_file_and_keeps_the_old_run(tmp_path, monkeypatch, capsys):
    """``train --overwrite`` over a run with a file that cannot be moved: one line, the file named."""
    from wdail_np import cli
    out = tmp_path / "run"
    before = old_run(out)
    monkeypatch.setattr(runfolder.os, "replace", Failing(name="summary.json", error=PermissionError(1, "Operation not permitted")))
    code = cli.main(["train", "--algo", "bc", "--env", "InvertedPendulum-v5", "--steps", "5", "--eval-episodes", "1",
                     "--out", str(out), "--overwrite"])
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert os.path.join(str(out), "summary.json") in err[0] and "Traceback" not in err[0]
    assert snapshot(out) == before
    shutil.rmtree(out)


def test_an_old_file_that_cannot_be_deleted_is_said_and_the_new_run_is_whole(tmp_path):
    """The swap has finished when the old files are deleted: one that cannot be (an immutable file in
    a folder where the old run had policy.npz) stays in a hidden folder, with a note."""
    out = tmp_path / "run"
    old_run(out, {k: v for k, v in OLD.items() if k != "policy.npz"})
    (out / "policy.npz").mkdir()
    (out / "policy.npz" / "stuck").write_text("x")
    if not _chattr("+i", out / "policy.npz" / "stuck"):
        pytest.skip("chattr +i is not available here")
    notes = []
    try:
        with new_run(str(out), RUN_FILES, describe, overwrite=True, log=notes.append) as setup:
            for name, body in NEW.items():
                with open(setup.path(name), "w") as f:
                    f.write(body)
            setup.commit()
        left = [p for p in out.iterdir() if p.name.startswith(runfolder.DONE_PREFIX)]
        assert len(left) == 1 and any("could not delete" in n and str(left[0]) in n for n in notes), notes
        assert {p.name: p.read_text() for p in out.iterdir() if p.is_file()} == {**NEW, **MINE}
    finally:
        for p in out.rglob("stuck"):
            _chattr("-i", p)
