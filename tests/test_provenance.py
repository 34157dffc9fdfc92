"""Provenance without machine paths, and a repository that cites nothing outside itself.

- ``wdail_np.experiments.provenance``: demo files named relative to the repository (by file name
  when outside it) with their sha256; the git commit of the code, ``-dirty`` when the package
  differs from it, the archived commit in a ``git archive`` copy, None without git;
- no tracked file holds an absolute path of a machine (text files, and the string arrays of
  every tracked ``.npz``);
- the package, the chapters, the tests and the README cite no file outside the repository and
  no issue number: what they rely on is written in ``notebooks/00_notes_on_the_paper.md``.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from wdail_np.experiments.provenance import code_commit, demo_record, file_sha256
from wdail_np.io.files import PACKAGE_DIR, portable_path

ROOT = Path(__file__).resolve().parents[1]
HAS_GIT = shutil.which("git") is not None


def _git(cwd, *args) -> str:
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@example.org", *args], cwd=cwd,
                          check=True, capture_output=True, text=True).stdout.strip()


def _in_checkout() -> bool:
    if not HAS_GIT:
        return False
    try:
        return Path(_git(ROOT, "rev-parse", "--show-toplevel")).resolve() == ROOT
    except subprocess.CalledProcessError:
        return False


def _tracked_files() -> list[str]:
    if not _in_checkout():
        pytest.skip("not a git checkout: no list of tracked files")
    return [f for f in _git(ROOT, "ls-files", "-z").split("\0") if f]


# ---------------------------------------------------------------------------------------------
# portable_path, demo_record
# ---------------------------------------------------------------------------------------------
def test_portable_path_is_repository_relative_inside_and_the_file_name_outside(tmp_path, monkeypatch):
    shipped = ROOT / "wdail_np" / "data" / "Hopper-v5.npz"
    assert portable_path(shipped) == "wdail_np/data/Hopper-v5.npz"
    monkeypatch.chdir(ROOT / "notebooks")  # a relative path is read from the working directory
    assert portable_path("../wdail_np/data/Hopper-v5.npz") == "wdail_np/data/Hopper-v5.npz"
    outside = tmp_path / "deep" / "folder" / "expert.npz"
    assert portable_path(outside) == "expert.npz"
    assert portable_path(outside, root=tmp_path) == "deep/folder/expert.npz"


def test_demo_record_of_a_shipped_file_names_it_and_hashes_its_bytes():
    path = ROOT / "wdail_np" / "data" / "Hopper-v5.npz"
    rec = demo_record(path)
    assert rec == {"demos": "wdail_np/data/Hopper-v5.npz",
                   "demos_sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def test_demo_record_of_a_file_outside_the_repository_keeps_only_its_name(tmp_path):
    f = tmp_path / "somewhere" / "my_expert.npz"
    f.parent.mkdir()
    np.savez(f, obs=np.arange(6.0).reshape(3, 2))
    rec = demo_record(f)
    assert rec["demos"] == "my_expert.npz"
    assert rec["demos_sha256"] == hashlib.sha256(f.read_bytes()).hexdigest() == file_sha256(f)
    assert str(tmp_path) not in str(rec)
    f.write_bytes(f.read_bytes() + b"\0")  # any change of the bytes changes the record
    assert demo_record(f)["demos_sha256"] != rec["demos_sha256"]


def test_demo_record_of_a_missing_file_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        demo_record(tmp_path / "nope.npz")


# ---------------------------------------------------------------------------------------------
# code_commit
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def repo(tmp_path):
    """A git repository laid out like this one: the package folder with a module and results/."""
    if not HAS_GIT:
        pytest.skip("git is not installed")
    root = tmp_path / "repo"
    pkg = root / PACKAGE_DIR.name
    (pkg / "results").mkdir(parents=True)
    (pkg / "core.py").write_text("x = 1\n")
    (root / "README.md").write_text("readme\n")
    _git(root, "init", "-q")
    _git(root, "add", ".")
    _git(root, "commit", "-qm", "first")
    return root


def test_code_commit_is_head_when_the_package_matches_it(repo):
    head = _git(repo, "rev-parse", "HEAD")
    assert code_commit(repo) == head and re.fullmatch(r"[0-9a-f]{40}", head)
    # what runs write into the package, and files outside the package, leave it clean
    (repo / "wdail_np" / "results" / "run").mkdir()
    (repo / "wdail_np" / "results" / "run" / "config.json").write_text("{}")
    (repo / "README.md").write_text("edited\n")
    assert code_commit(repo) == head


@pytest.mark.parametrize("change", ["modified", "untracked"])
def test_code_commit_says_dirty_when_package_files_differ(repo, change):
    head = _git(repo, "rev-parse", "HEAD")
    if change == "modified":
        (repo / "wdail_np" / "core.py").write_text("x = 2\n")
    else:
        (repo / "wdail_np" / "new_module.py").write_text("y = 1\n")
    assert code_commit(repo) == head + "-dirty"


def test_code_commit_without_git_is_none_or_the_archived_commit(tmp_path, monkeypatch):
    plain = tmp_path / "copy"  # a copy of the package outside any checkout
    plain.mkdir()
    assert code_commit(plain) is None  # the checkout's placeholder "$Format:%H$" is not a commit
    assert code_commit(plain, archived="ab" * 20) == "ab" * 20
    monkeypatch.setenv("PATH", str(tmp_path / "no-bin"))  # no git at all: no crash
    assert code_commit(ROOT) is None


def test_a_git_archive_copy_carries_its_commit():
    """``.gitattributes`` marks provenance.py export-subst, so a frozen copy made with
    ``git archive`` knows the commit it came from (read when there is no ``.git``)."""
    if not _in_checkout():
        pytest.skip("not a git checkout")
    rel = "wdail_np/experiments/provenance.py"
    assert _git(ROOT, "check-attr", "export-subst", "--", rel).endswith("export-subst: set")
    try:
        _git(ROOT, "cat-file", "-e", f"HEAD:{rel}")
    except subprocess.CalledProcessError:
        pytest.skip(f"{rel} is not committed yet")
    tar = subprocess.run(["git", "archive", "--format=tar", "HEAD", "--", rel], cwd=ROOT, check=True,
                         capture_output=True).stdout
    head = _git(ROOT, "rev-parse", "HEAD")
    assert f'_ARCHIVED_COMMIT = "{head}"'.encode() in tar


# ---------------------------------------------------------------------------------------------
# no machine paths, no citations of files outside the repository
# ---------------------------------------------------------------------------------------------
# an absolute path of a machine, where a path starts (not inside a URL or a relative path)
MACHINE_PATH = re.compile(r"(?<![\w.])/(?:work|tmp|home|root|Users|mnt)/[\w.-]+")


def _machine_paths_in(path: Path) -> list[str]:
    if path.suffix == ".npz":  # strings in an npz are UTF-32 arrays: read them as strings
        with np.load(path, allow_pickle=False) as z:
            texts = [str(s) for k in z.files if z[k].dtype.kind in "US" for s in np.atleast_1d(z[k]).ravel()]
    else:
        try:
            texts = [path.read_text(encoding="utf-8")]
        except UnicodeDecodeError:  # images and other binary files hold no records
            return []
    return [m.group(0) for t in texts for m in MACHINE_PATH.finditer(t)]


def test_the_machine_path_pattern():
    def machine(top, rest):  # built at run time, so this file holds no machine path itself
        return "/" + top + "/" + rest

    for bad in (machine("work", "frozen3/wdail_np/data/Hopper-v5.npz"), "--out " + machine("home", "me/runs"),
                '"' + machine("tmp", "x.npz") + '"', machine("Users", "me/a"), "C:" + machine("Users", "me/a"),
                machine("mnt", "d"), machine("root", "r")):
        assert MACHINE_PATH.search(bad), bad
    for fine in ("wdail_np/results/x", "https://example.org/home/page", "../tmp/x", "runs/tmp/a",
                 "${TMPDIR:-/tmp}", "wdail_np/data/Hopper-v5.npz"):
        assert not MACHINE_PATH.search(fine), fine


def test_no_tracked_file_records_an_absolute_machine_path():
    """Run records name files relative to the repository (notes: provenance); an absolute path means
    nothing on another machine. No file is exempt."""
    leaks = {}
    for rel in _tracked_files():
        path = ROOT / rel
        if path.is_file():
            found = _machine_paths_in(path)
            if found:
                leaks[rel] = sorted(set(found))[:3]
    assert not leaks, f"{len(leaks)} tracked files hold absolute machine paths, e.g. {dict(list(leaks.items())[:5])}"


# a citation of the developers' sheet, of a folder beside the repository, or of an issue number
CITATION = re.compile(r"REFERENCE( ?§|\.md)|\.\./shared|shared/pape[r]|\b[Ii]ssues? \d+")
CITATION_SCOPE = ("wdail_np", "notebooks", "tests", "README.md")


def test_the_citation_pattern():
    sheet, issue = "REFER" + "ENCE", "iss" + "ue"  # built at run time, so this file cites nothing itself
    for bad in (sheet + " §3", sheet + ".md §7", "see ../" + "shared/x", "shared/" + "paper/x.tex",
                f"({issue} 7)", f"{issue}s 6 and 7"):
        assert CITATION.search(bad), bad
    for fine in ("notes §3", "notebooks/00_notes_on_the_paper.md §7", "Gymnasium issue #1141", "the issue"):
        assert not CITATION.search(fine), fine


def test_nothing_cites_a_file_outside_the_repository_or_an_issue_number():
    hits = {}
    for rel in _tracked_files():
        if rel.split("/")[0] not in CITATION_SCOPE or not (ROOT / rel).is_file():
            continue
        try:
            text = (ROOT / rel).read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found = [m.group(0) for m in CITATION.finditer(text)]
        if found:
            hits[rel] = sorted(set(found))
    assert not hits, f"cite notebooks/00_notes_on_the_paper.md instead: {hits}"


NOTES = ROOT / "notebooks" / "00_notes_on_the_paper.md"
# "notes §3.3" in code, "00_notes_on_the_paper.md §2.1" or a link "00_notes_on_the_paper.md#21-settings"
NOTES_SECTION = re.compile(r"(?:\bnotes|00_notes_on_the_paper\.md) §(\d+(?:\.\d+)?)")
NOTES_ANCHOR = re.compile(r"00_notes_on_the_paper\.md#([\w-]+)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_pointer_into_the_notes_names_a_section_that_exists():
    headings = re.findall(r"^#{2,3} (.+)$", NOTES.read_text(encoding="utf-8"), flags=re.M)
    numbers = {m.group(1) for h in headings for m in [re.match(r"(\d+(?:\.\d+)?)\.? ", h)] if m}
    anchors = {_slug(h) for h in headings}
    assert {"1", "2", "3", "3.3", "7", "8"} <= numbers and "3-pitfalls" in anchors
    missing, cited = [], 0
    for rel in sorted(set(_tracked_files()) | {str(NOTES.relative_to(ROOT))}):
        if rel.split("/")[0] not in CITATION_SCOPE or not rel.endswith((".py", ".md", ".ipynb")):
            continue
        text = (ROOT / rel).read_text(encoding="utf-8")
        for m in NOTES_SECTION.finditer(text):
            cited += 1
            if m.group(1) not in numbers:
                missing.append(f"{rel}: §{m.group(1)}")
        for m in NOTES_ANCHOR.finditer(text):
            cited += 1
            if m.group(1) not in anchors:
                missing.append(f"{rel}: #{m.group(1)}")
    assert cited > 10 and not missing, missing


# ---------------------------------------------------------------------------------------------
# the records the code writes
# ---------------------------------------------------------------------------------------------
def _json(path):
    with open(path) as f:
        return json.load(f)


@pytest.mark.slow
def test_a_bc_run_records_its_demo_file_by_name_with_its_sha256_and_resumes_only_with_it(tmp_path):
    from wdail_np.experiments.resume import resume_run
    from wdail_np.experiments.train import train_main
    shipped = ROOT / "wdail_np" / "data" / "InvertedPendulum-v5.npz"
    elsewhere = tmp_path / "far" / "away" / "pendulum_expert.npz"
    elsewhere.parent.mkdir(parents=True)
    shutil.copy(shipped, elsewhere)
    out = tmp_path / "run"
    train_main("bc", "InvertedPendulum-v5", str(out), num_trajs=1, steps=20, demos=str(elsewhere), log=lambda *_: None)
    cfg = _json(out / "config.json")
    assert cfg["demos"] == "pendulum_expert.npz" and cfg["demos_sha256"] == file_sha256(shipped)
    assert "demos_file" not in cfg and str(tmp_path) not in json.dumps(cfg)
    assert cfg["code_commit"] == code_commit()
    (out / "summary.json").unlink()  # an unfinished BC run: --resume runs it again from its demo file
    with pytest.raises(FileNotFoundError, match="pendulum_expert.npz.*pass --demos"):
        resume_run(str(out), log=lambda *_: None)  # outside the repository: the record cannot find it
    other = tmp_path / "other.npz"
    other.write_bytes(elsewhere.read_bytes() + b"\0")
    with pytest.raises(ValueError, match="--demos .*other.npz .the run used pendulum_expert.npz, sha256"):
        resume_run(str(out), log=lambda *_: None, demos=str(other))
    assert resume_run(str(out), log=lambda *_: None, demos=str(elsewhere))["final_normalized_score"] is not None


@pytest.mark.slow
def test_a_wdail_run_records_the_shipped_file_and_its_checkpoint_agrees(tmp_path):
    from wdail_np.experiments.resume import resume_run
    from wdail_np.experiments.train import train_main
    out = tmp_path / "run"
    kw = dict(num_trajs=1, steps=2048, eval_every=2048, eval_episodes=1, warmup_epochs=1, critic_epochs=1)
    train_main("wdail", "InvertedPendulum-v5", str(out), log=lambda *_: None, **kw)
    cfg = _json(out / "config.json")
    assert cfg["demos"] == "wdail_np/data/InvertedPendulum-v5.npz"
    assert cfg["demos_sha256"] == file_sha256(ROOT / cfg["demos"]) and "demos_file" not in cfg
    with np.load(out / "checkpoint.npz", allow_pickle=False) as z:
        assert json.loads(str(z["checkpoint/meta"]))["config"]["demos"] == cfg["demos"]
    (out / "summary.json").unlink()
    assert resume_run(str(out), log=lambda *_: None)["env_steps"] == 2048  # the record resumes as it is


@pytest.mark.slow
def test_an_expert_file_records_its_command_without_a_machine_path(tmp_path):
    from wdail_np.experiments.experts import expert_main
    out = tmp_path / "deep" / "pendulum.npz"
    out.parent.mkdir()
    expert_main("InvertedPendulum-v5", 512, 0, str(out), episodes=1, log=lambda *_: None,
                rollout_steps=256, minibatch_size=64, epochs=1)
    with np.load(out, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
    assert "--out pendulum.npz " in meta["command"] and str(tmp_path) not in json.dumps(meta)
