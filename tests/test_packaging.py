"""The install declares what the package needs, and an installed package behaves.

- ``pyproject.toml`` pins what ``requirements.txt`` pins: the runtime (numpy, gymnasium with MuJoCo,
  mujoco, threadpoolctl) as dependencies, the rest as the extras ``notebooks`` and ``test``;
- the wheel holds every module, the shipped demonstrations and no committed results, and declares
  those dependencies (slow: it builds the wheel);
- a command whose optional part is missing (a figure without matplotlib, a GIF without Pillow) ends
  with one line naming ``pip install 'wdail_np[notebooks]'``, never a traceback;
- the commands that write reports (``report``, ``benchmark``, ``horizons``) never write into an
  installed package's folder: they refuse in one line, or write where ``--out`` says.
"""
from __future__ import annotations

import builtins
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from wdail_np import cli
from wdail_np.experiments import provenance

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = {"numpy", "gymnasium", "mujoco", "threadpoolctl"}
EXTRA = "pip install 'wdail_np[notebooks]'"


def _name(req: str) -> str:
    return re.split(r"[\[=<>!~; ]", req.strip(), maxsplit=1)[0].lower().replace("_", "-")


def requirements_pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.txt").read_text(encoding="utf-8").splitlines():
        req = line.split("#")[0].strip()
        if req and not req.startswith("-"):
            pins[_name(req)] = req
    return pins


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_pyproject_pins_what_requirements_pins():
    project, pins = pyproject(), requirements_pins()
    deps = {_name(r): r for r in project["dependencies"]}
    extras = {_name(r): r for reqs in project["optional-dependencies"].values() for r in reqs
              if _name(r) != "wdail-np"}
    assert set(deps) == RUNTIME, deps
    assert not set(deps) & set(extras), "a runtime dependency is also an extra"
    declared = {**deps, **extras}
    assert set(declared) == set(pins), (f"only in requirements.txt: {sorted(set(pins) - set(declared))}; "
                                        f"only in pyproject.toml: {sorted(set(declared) - set(pins))}")
    differ = {n: (declared[n], pins[n]) for n in pins if declared[n].replace(" ", "") != pins[n].replace(" ", "")}
    assert not differ, f"pinned differently (pyproject, requirements): {differ}"
    assert {"matplotlib", "pillow", "jupyter", "nbclient", "nbformat", "ipykernel"} <= set(
        map(_name, project["optional-dependencies"]["notebooks"]))
    assert {"pytest", "hypothesis", "pytest-xdist"} <= set(map(_name, project["optional-dependencies"]["test"]))


def test_gitignore_covers_what_a_build_leaves():
    ignored = (ROOT / ".gitignore").read_text(encoding="utf-8").split()
    assert "build/" in ignored and any(p.startswith("*.egg-info") for p in ignored)


def _sources(dest: Path) -> Path:
    """The files a clone has, without the committed results (a build needs none of them)."""
    files = subprocess.run(["git", "ls-files", "pyproject.toml", "README.md", "wdail_np"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    if not files:
        pytest.skip("not a git checkout")
    for f in files:
        if not f.startswith("wdail_np/results/"):
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dest / f)
    return dest


def build_wheel(tmp_path: Path) -> Path:
    src = _sources(tmp_path / "src")
    out = tmp_path / "dist"
    tries = [["--no-build-isolation"], []]  # the venv's setuptools; else a fresh one from the index
    errors = []
    for extra in tries:
        p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", *extra, "-w", str(out), str(src)],
                           capture_output=True, text=True, timeout=300)
        wheels = sorted(out.glob("wdail_np-*.whl"))
        if p.returncode == 0 and wheels:
            return wheels[0]
        errors.append(p.stdout[-300:] + p.stderr[-300:])
    pytest.skip(f"no wheel could be built here (no bdist_wheel and no index?): {errors}")


@pytest.mark.slow
def test_the_wheel_holds_the_package_and_declares_its_dependencies(tmp_path):
    wheel = build_wheel(tmp_path)
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "wdail_np").rglob("*.py")
               if "results" not in p.relative_to(ROOT).parts and "__pycache__" not in p.parts}
    assert modules and modules <= names, f"missing from the wheel: {sorted(modules - names)[:5]}"
    data = {f"wdail_np/data/{env}.npz" for env in ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "InvertedPendulum-v5")}
    assert data <= names
    assert not [n for n in names if n.startswith("wdail_np/results/")], "committed results do not ship"
    requires = re.findall(r"^Requires-Dist: (.+)$", meta, flags=re.M)
    pins = requirements_pins()
    runtime = {_name(r): r for r in requires if "extra ==" not in r}
    assert set(runtime) == RUNTIME and all(runtime[n].replace(" ", "") == pins[n] for n in runtime), runtime
    assert re.search(r"^Provides-Extra: notebooks$", meta, flags=re.M) and re.search(r"^Provides-Extra: test$", meta, flags=re.M)
    assert any(r.startswith("matplotlib==") and 'extra == "notebooks"' in r for r in requires)


@pytest.mark.slow
def test_an_installed_package_writes_no_report_into_its_folder(tmp_path):
    """The wheel installed into a folder of its own (not a clone): ``benchmark`` and ``report``
    refuse in one line, ``horizons`` refuses without ``--out``; the package's folder is untouched."""
    wheel = build_wheel(tmp_path)
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--target", str(site),
                        str(wheel)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    before = sorted(str(f.relative_to(site)) for f in site.rglob("*") if "__pycache__" not in f.parts)
    for argv in (["benchmark"], ["report"], ["horizons"], ["benchmark", "--readme", str(site / "wdail_np" / "x.md")]):
        r = subprocess.run([sys.executable, "-m", "wdail_np", *argv], cwd=cwd, env=env, capture_output=True,
                           text=True, timeout=120)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), (argv, r.stderr)
        assert "installed package" in lines[0] and "clone" in lines[0], lines[0]
        assert str(site) not in lines[0] or argv[0] == "benchmark" and "--readme" in argv
    after = sorted(str(f.relative_to(site)) for f in site.rglob("*") if "__pycache__" not in f.parts)
    assert after == before
    r = subprocess.run([sys.executable, "-c", "from wdail_np.experiments.provenance import source_checkout; "
                        "print(source_checkout())"], cwd=cwd, env=env, capture_output=True, text=True)
    assert r.stdout.strip() == "False", r


def test_a_clone_writes_its_reports_where_they_belong():
    """From this checkout nothing is refused (the committed results are here)."""
    assert provenance.source_checkout()
    provenance.check_report_target(str(ROOT / "wdail_np" / "results" / "claims.md"), "report", "--claims")


def test_an_installed_package_refuses_to_write_inside_itself(tmp_path):
    pkg = tmp_path / "site-packages" / "wdail_np"
    (pkg / "results").mkdir(parents=True)
    assert not provenance.source_checkout(pkg)
    with pytest.raises(ValueError, match=r"horizons writes .*inside the installed package.*pass --out"):
        provenance.check_report_target(str(pkg / "results" / "h.csv"), "horizons", "--out", package_dir=pkg)
    provenance.check_report_target(str(tmp_path / "mine.csv"), "horizons", "--out", package_dir=pkg)  # elsewhere: fine
    (pkg.parent / "pyproject.toml").write_text('[project]\nname = "wdail_np"\n')
    assert provenance.source_checkout(pkg)  # the check can tell a clone


# ---------------------------------------------------------------------------------------------
# a missing optional part: one line naming the extra
# ---------------------------------------------------------------------------------------------
@pytest.fixture
def without(monkeypatch):
    """Make the named top-level modules impossible to import (as if not installed)."""
    def hide(*names):
        real = builtins.__import__

        def fake(name, *a, **kw):
            if name.split(".")[0] in names:
                raise ModuleNotFoundError(f"No module named '{name}'", name=name)
            return real(name, *a, **kw)

        for mod in list(sys.modules):
            if mod.split(".")[0] in names:
                monkeypatch.delitem(sys.modules, mod)
        monkeypatch.setattr(builtins, "__import__", fake)
    return hide


def _one_error_line(capsys, code) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert "Traceback" not in err[0]
    return err[0]


def test_plot_without_matplotlib_names_the_extra(tmp_path, capsys, without):
    run = ROOT / "wdail_np" / "results" / "robust_default" / "demo_seeds" / "seed-0"  # a committed run
    without("matplotlib")
    line = _one_error_line(capsys, cli.main(["plot", str(run), "--out", str(tmp_path / "f.png")]))
    assert line == f"error: plot: matplotlib (figures) is not installed: {EXTRA}"
    assert not (tmp_path / "f.png").exists()


def test_a_gif_without_pillow_names_the_extra(capsys, without, tmp_path):
    without("PIL")
    code = cli.main(["evaluate", "--policy", str(ROOT / "wdail_np" / "data" / "InvertedPendulum-v5.npz"),
                     "--episodes", "1", "--gif", str(tmp_path / "e.gif")])
    line = _one_error_line(capsys, code)
    assert line == f"error: evaluate: Pillow (GIFs) is not installed: {EXTRA}"


def test_the_demo_without_matplotlib_and_pillow_says_what_to_install(tmp_path, without, monkeypatch):
    """The main job needs neither: the run and its numbers stand, the curve and the GIF are one line each."""
    from wdail_np.experiments import evaluate_plot_demo as E
    summary = {"final_normalized_score": 0.5, "env_steps": 2048, "wall_seconds": 6.0}
    monkeypatch.setattr(E, "train_main", lambda *a, **kw: summary)
    monkeypatch.setattr(E, "plot_main", lambda *a: __import__("matplotlib"))
    monkeypatch.setattr(E, "load_policy", lambda *a: (None, {}))
    import numpy as np
    from wdail_np.experiments import render
    monkeypatch.setattr(render, "rollout_frames", lambda *a, **kw: (np.zeros((2, 4, 4, 3), np.uint8), None))
    without("matplotlib", "PIL")
    lines = []
    assert E.demo_main(str(tmp_path / "demo"), log=lines.append) is summary
    assert lines[0] == f"(no learning curve: matplotlib (figures) is not installed: {EXTRA})"
    assert lines[1] == f"(no GIF: Pillow (GIFs) is not installed: {EXTRA})"
    assert lines[2].startswith("normalised score 0.500") and "curve" not in lines[2] and "GIF" not in lines[2]


def test_an_import_error_of_the_package_itself_is_not_hidden(monkeypatch):
    """Only modules of the extras become the one line: a broken import of our own stays loud."""
    from wdail_np.experiments.evaluate_plot_demo import missing_part
    assert missing_part(ModuleNotFoundError("x", name="wdail_np.nope")) is None
    assert "pip install" in missing_part(ModuleNotFoundError("x", name="gymnasium.envs"))
    assert EXTRA in missing_part(ModuleNotFoundError("x", name="matplotlib.pyplot"))
