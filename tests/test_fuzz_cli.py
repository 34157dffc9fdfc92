"""Fuzzing the command line, with hypothesis.

1. Flags: one flag of a command gets a hostile value (negative, zero, huge, NaN, inf, empty, a
   string where a number belongs, unicode, a path to a device, a FIFO or a folder).
2. Run folders: one field of a real run is mutated (a ``config.json`` key removed, renamed or
   retyped; a ``progress.csv`` column dropped or garbled; a ``checkpoint.npz`` or ``policy.npz``
   array removed, reshaped, made NaN or retyped), then a command reads the folder.

Every outcome must be a clean run or a refusal: exit code 2, one line on stderr starting with
``error:`` that names the flag, its value or the file, no traceback; after a refusal the folder
is unchanged (bytes and modification times) and no new output exists. Commands run in this
process (``cli.main``) under an alarm, so a hang fails the example instead of freezing the run.
"""
import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from wdail_np import cli

# one pytest-xdist worker runs this whole file, so its module-scoped runs are made once
pytestmark = pytest.mark.xdist_group("test_fuzz_cli")

ROOT = Path(__file__).resolve().parents[1]
ENV = "InvertedPendulum-v5"
TRACEBACK_WORDS = ("Traceback", "[Errno", "ufunc", "broadcast", "object has no attribute", "is not iterable")
FUZZ = dict(deadline=None, database=None, phases=(Phase.explicit, Phase.reuse, Phase.generate),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.filter_too_much])


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def call(argv, cwd, timeout=30):
    """cli.main(argv) in ``cwd`` under an alarm: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    old_cwd, old = os.getcwd(), signal.signal(signal.SIGALRM, _alarm)
    os.chdir(cwd)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main([str(a) for a in argv])
            except SystemExit as e:
                code = e.code
    except Hang:
        pytest.fail(f"{argv} still running after {timeout} s")
    except BaseException as e:  # a traceback the user would have seen
        pytest.fail(f"{argv} raised {type(e).__name__}: {e}")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        os.chdir(old_cwd)
    return code, out.getvalue(), err.getvalue()


def snapshot(path):
    path = Path(path)
    if not path.exists():
        return None
    if not path.is_dir():
        return {".": (path.stat().st_size, path.stat().st_mtime_ns)}
    out = {}
    for root, _, files in os.walk(path):
        for f in files:
            p = Path(root, f)
            out[str(p.relative_to(path))] = ("fifo" if p.is_fifo() else p.read_bytes(), p.stat().st_mtime_ns)
    return out


def refusal_line(argv, code, err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, f"{argv}: exit {code}; stderr {err[-2000:]!r}"
    assert len(lines) == 1 and lines[0].startswith("error: "), f"{argv}: stderr {err[-2000:]!r}"
    for w in TRACEBACK_WORDS:
        assert w not in lines[0], f"{argv}: {lines[0]!r}"
    return lines[0]


# --------------------------------------------------------------------------------------------
# the runs the examples start from (made once, by the command line)
# --------------------------------------------------------------------------------------------
def _cli(argv):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, "-m", "wdail_np", *map(str, argv)], capture_output=True, text=True,
                       timeout=600, cwd=ROOT, env=env)
    assert p.returncode in (0, 130), p.stderr
    return p


@pytest.fixture(scope="module")
def base_runs(tmp_path_factory):
    """'wdail': a finished WDAIL run of 2 iterations; 'wdail_unfinished': the same without
    summary.json (as if killed after the last checkpoint); 'bc' and 'bc_unfinished' likewise."""
    base = tmp_path_factory.mktemp("fuzz_runs")
    tiny = ["--env", ENV, "--eval-every", "2048", "--eval-episodes", "1", "--checkpoint-every", "1"]
    _cli(["train", "--algo", "wdail", "--steps", "4096", *tiny, "--out", base / "wdail"])
    # killed after its last checkpoint, before summary.json: --resume only finishes it (cheap)
    shutil.copytree(base / "wdail", base / "wdail_unfinished")
    (base / "wdail_unfinished" / "summary.json").unlink()
    _cli(["train", "--algo", "bc", "--env", ENV, "--steps", "50", "--eval-episodes", "1", "--out", base / "bc"])
    bc_unfinished = base / "bc_unfinished"
    shutil.copytree(base / "bc", bc_unfinished)
    (bc_unfinished / "summary.json").unlink()
    return base


@contextlib.contextmanager
def scratch(base_runs):
    """A fresh folder with copies of the runs, a FIFO, an empty folder; removed afterwards."""
    d = Path(tempfile.mkdtemp(prefix="fuzz_"))
    try:
        for name in ("wdail", "wdail_unfinished", "bc", "bc_unfinished"):
            shutil.copytree(base_runs / name, d / name)
        os.mkfifo(d / "fifo")
        (d / "folder").mkdir()
        (d / "work").mkdir()
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


# ============================================================================================
# 1. flags
# ============================================================================================
NUMBERS = ["-1", "0", "-0", "1e300", "nan", "inf", "-inf", "", "abc", "ünïcødé", "1" + "0" * 30, str(2**63), "2.5",
           "0x10", " 5", "-1e-300", "9" * 400, "1e-320"]
PATHS = ["/dev/null", "/dev/zero", "FIFO", "FOLDER", "", "no/such/dir/x", "ünï", "9" * 300]
hostile = st.sampled_from(NUMBERS + PATHS)

COMMANDS = {
    # a new BC run: a clean run is cheap
    "train_bc": (["train", "--algo", "bc", "--env", ENV, "--steps", "20", "--eval-episodes", "1", "--out", "NEW"],
                 ["--steps", "--num-trajs", "--subsample", "--seed", "--demos", "--eval-episodes", "--lr", "--out",
                  "--env", "--critic-lr", "--eval-every", "--leave-out-weak", "--obs-norm"]),
    # WDAIL into a folder holding a finished run (no --overwrite): every outcome is a refusal
    "train_wdail": (["train", "--algo", "wdail", "--env", ENV, "--steps", "2048", "--out", "wdail"],
                    ["--steps", "--num-trajs", "--subsample", "--seed", "--demos", "--eval-every", "--eval-episodes",
                     "--lr", "--critic-lr", "--gp-lambda", "--reward-shape", "--critic-loss", "--checkpoint-every",
                     "--env", "--algo", "--leave-out-weak", "--obs-norm"]),
    # options next to --resume must agree with the saved run
    "resume": (["train", "--resume", "wdail_unfinished"],
               ["--steps", "--seed", "--checkpoint-every", "--demos", "--gp-lambda", "--lr", "--out", "--resume",
                "--leave-out-weak", "--obs-norm"]),
    "evaluate": (["evaluate", "--policy", "wdail/policy.npz", "--episodes", "1"],
                 ["--policy", "--episodes", "--seed", "--env"]),
    "sweep": (["sweep", "--envs", ENV, "--algos", "bc", "--out", "NEW", "--print-commands"],
              ["--envs", "--algos", "--shapes", "--num-trajs", "--seeds", "--steps", "--jobs", "--subsample", "--out",
               "--critic-loss", "--obs-norm"]),
    "plot": (["plot", "wdail", "--out", "NEW.png"], ["--out", "DIR"]),
}


def resolve(value, d):
    return {"FIFO": str(d / "fifo"), "FOLDER": str(d / "folder")}.get(value, value)


@pytest.mark.slow
@settings(max_examples=70, **FUZZ)
@given(command=st.sampled_from(sorted(COMMANDS)), data=st.data())
def test_hostile_flag_values(base_runs, command, data):
    argv, flags = COMMANDS[command]
    flag = data.draw(st.sampled_from(flags), label="flag")
    value = data.draw(hostile, label="value")
    with scratch(base_runs) as d:
        v = resolve(value, d)
        argv = [str(d / a) if a in ("NEW", "NEW.png", "wdail", "wdail_unfinished", "wdail/policy.npz") else a
                for a in argv]
        if flag == "DIR":
            argv[1] = v
        elif flag in argv:
            argv[argv.index(flag) + 1] = v
        else:
            argv += [flag, v]
        watched = [d / n for n in ("wdail", "wdail_unfinished", "folder")]
        before = [snapshot(w) for w in watched]
        code, out, err = call(argv, cwd=d / "work")
        new = d / ("NEW.png" if command == "plot" else "NEW")
        if code == 0:
            assert "Traceback" not in err, err
            if command == "train_bc":
                target = Path(argv[argv.index("--out") + 1])
                target = target if target.is_absolute() else d / "work" / target
                assert (target / "summary.json").is_file(), (argv, out, err)
            elif command == "evaluate":
                assert np.isfinite(json.loads(out.strip().splitlines()[-1])["mean_return"])
            elif command == "sweep":
                assert not new.exists() and not any((d / "work").iterdir())  # --print-commands writes nothing
            elif command == "train_wdail":
                pytest.fail(f"{argv}: replaced or ran over a finished run without --overwrite")
            return
        line = refusal_line(argv, code, err)
        named = [flag, "--out"] + ([value, v] if value else []) + [str(w) for w in watched]
        if command == "plot":
            named += ["progress.csv", "figure", "dirs", "run folder"]
        assert any(n and n in line for n in named), f"{argv}: {line!r} names neither {flag} nor its value"
        if "non-finite" not in line:  # a run that diverged did start; every other refusal touched nothing
            assert [snapshot(w) for w in watched] == before, argv
            assert not new.exists() and not any((d / "work").iterdir()), (argv, line)


# ============================================================================================
# 2. run folders mutated field by field
# ============================================================================================
RETYPES = [None, "x", -1, 0, 1e300, [], {}, True, 2.5, "ünï", [1, 2]]


@st.composite
def config_mutation(draw, keys, nested):
    kind = draw(st.sampled_from(["remove", "rename", "retype", "retype_nested"]))
    if kind == "retype_nested":
        return kind, draw(st.sampled_from(nested)), draw(st.sampled_from(RETYPES))
    return kind, draw(st.sampled_from(keys)), draw(st.sampled_from(RETYPES))


def mutate_config(path, mutation):
    kind, key, value = mutation
    c = json.loads(path.read_text())
    if kind == "remove":
        c.pop(key, None)
    elif kind == "rename":
        if key in c:
            c[key + "_renamed"] = c.pop(key)
    elif kind == "retype":
        c[key] = value
    else:
        outer, inner = key
        if isinstance(c.get(outer), dict):
            c[outer][inner] = value
    path.write_text(json.dumps(c))


def mutate_csv(path, kind, col):
    rows = [ln.split(",") for ln in path.read_text().splitlines()]
    header = rows[0]
    k = header.index(col) if col in header else 0
    if kind == "drop_column":
        rows = [[v for i, v in enumerate(r) if i != k] for r in rows]
    elif kind == "garble_cell" and len(rows) > 1:
        rows[1][k] = "garbage"
    elif kind == "garble_header":
        rows[0][k] = "\x00\ufffd"
    elif kind == "extra_cells" and len(rows) > 1:
        rows[1] += ["1", "2", "3"]
    elif kind == "header_only":
        rows = rows[:1]
    if kind == "empty":
        path.write_text("")
    elif kind == "binary":
        path.write_bytes(bytes(range(256)))
    else:
        path.write_text("\n".join(",".join(r) for r in rows) + "\n")


def mutate_npz(path, key, kind):
    with np.load(path, allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    v = a.get(key)
    if v is None:
        return
    if kind == "remove":
        del a[key]
    elif kind == "nan" and v.dtype.kind == "f" and v.size:
        v = v.copy()
        v.flat[0] = np.nan
        a[key] = v
    elif kind == "inf" and v.dtype.kind == "f" and v.size:
        a[key] = np.full_like(v, np.inf)
    elif kind == "huge" and v.dtype.kind in "fiu" and v.size:
        a[key] = (v.astype(np.float64) * 0 + 1e300)
    elif kind == "reshape":
        a[key] = v.reshape(-1)[:-1] if v.size > 1 else np.stack([v, v])
    elif kind == "transpose" and v.ndim == 2:
        a[key] = v.T
    elif kind == "retype_str":
        a[key] = v.astype(str)
    elif kind == "retype_bool":
        a[key] = v.astype(bool) if v.dtype.kind != "U" else np.array(True)
    elif kind == "scalar":
        a[key] = np.array(0.5)
    elif kind == "negate" and v.dtype.kind in "fi":
        a[key] = -v - 1
    np.savez(path, **a)


def npz_keys(path):
    with np.load(path, allow_pickle=False) as z:
        return sorted(z.files)


NPZ_KINDS = ["remove", "nan", "inf", "huge", "reshape", "transpose", "retype_str", "retype_bool", "scalar", "negate"]
CSV_KINDS = ["drop_column", "garble_cell", "garble_header", "extra_cells", "header_only", "empty", "binary"]


@pytest.mark.slow
@settings(max_examples=45, **FUZZ)
@given(data=st.data())
def test_mutated_run_folders(base_runs, data):
    """One field of a run folder mutated, then resume / plot / evaluate / train / sweep --summarize."""
    run = data.draw(st.sampled_from(["wdail_unfinished", "bc_unfinished", "wdail", "bc"]), label="run")
    folder = base_runs / run
    target = data.draw(st.sampled_from(["config.json", "progress.csv", "policy.npz"]
                                       + (["checkpoint.npz"] if run.startswith("wdail") else [])), label="file")
    if target == "config.json":
        cfg = json.loads((folder / "config.json").read_text())
        nested = [(o, i) for o in ("ppo", "bc") if isinstance(cfg.get(o), dict) for i in cfg[o]]
        mutation = data.draw(config_mutation(sorted(cfg), nested or [("ppo", "lr")]), label="mutation")
    elif target == "progress.csv":
        header = (folder / "progress.csv").read_text().splitlines()[0].split(",")
        mutation = (data.draw(st.sampled_from(CSV_KINDS), label="kind"), data.draw(st.sampled_from(header), label="column"))
    else:
        mutation = (data.draw(st.sampled_from(npz_keys(folder / target)), label="array"),
                    data.draw(st.sampled_from(NPZ_KINDS), label="kind"))
    if run.endswith("unfinished"):
        commands = ["resume", "train_new_over", "evaluate"]
    else:
        commands = ["plot", "evaluate", "train_new_over", "summarize"]
    command = data.draw(st.sampled_from(commands), label="command")
    with scratch(base_runs) as d:
        f = d / run
        if target == "config.json":
            mutate_config(f / target, mutation)
        elif target == "progress.csv":
            mutate_csv(f / target, *mutation)
        else:
            mutate_npz(f / target, *mutation)
        watched = f
        if command == "summarize":
            sw = d / "sweep"
            (sw / ENV).mkdir(parents=True)
            shutil.move(str(f), sw / ENV / ("wdail-exp-n4-s0" if run == "wdail" else "bc-n4-s0"))
            watched = sw
            argv = ["sweep", "--envs", ENV, "--algos", "wdail" if run == "wdail" else "bc", "--steps", "4096",
                    "--out", sw, "--summarize"]
        elif command == "resume":
            argv = ["train", "--resume", f]
        elif command == "plot":
            argv = ["plot", f, "--out", d / "work" / "fig.png"]
        elif command == "evaluate":
            argv = ["evaluate", "--policy", f / "policy.npz", "--episodes", "1"]
        else:
            argv = ["train", "--algo", "bc", "--env", ENV, "--steps", "20", "--eval-episodes", "1", "--out", f]
        before = snapshot(watched)
        code, out, err = call(argv, cwd=d / "work")
        if code == 0:
            assert "Traceback" not in err, err
            if command == "resume":
                assert (f / "summary.json").is_file()
            elif command == "plot":
                assert (d / "work" / "fig.png").is_file()
            elif command == "evaluate":
                assert np.isfinite(json.loads(out.strip().splitlines()[-1])["mean_return"])
            elif command == "train_new_over":
                pytest.fail(f"{argv}: ran over a run without --overwrite")
            return
        line = refusal_line(argv, code, err)
        assert str(watched) in line or target in line or "--" in line, f"{argv}: {line!r} names no file or flag"
        if "non-finite" not in line:
            assert snapshot(watched) == before, (argv, line)
            assert not any((d / "work").iterdir()), (argv, line)
