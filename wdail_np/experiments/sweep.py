"""``python -m wdail_np sweep``: a grid of ``train`` runs, J at a time, resumable.

Every run gets its own folder ``DIR/<env>/<algo>[-<shape>]-n<num_trajs>-s<seed>[-fh]``. A run whose
folder holds ``summary.json`` is finished and skipped; an interrupted one continues from its
``checkpoint.npz`` with ``--resume`` (the same result as an uninterrupted run; its own settings
are passed along, so a grid whose settings changed is refused rather than mixed), and one without
a checkpoint is started again from scratch with ``--overwrite``. So the same command can be
re-run in a later session until the grid is complete, and run twice at once on two cores or
machines sharing DIR: a sweep claims a cell before it starts its run (``CLAIM``, a lock file in
the cell's folder, held until the run ends), and skips, without counting it as failed, a cell
another sweep holds or finished meanwhile; each cell's ``train.log`` is written by the one run that
holds it, and ``sweep_commands.json`` is appended under its own lock and replaced whole
(``record_command``), so no entry is lost and none is half written. ``--print-commands`` prints
the pending ``train`` commands instead (one per line, for GNU parallel or a Slurm array);
``--summarize`` collects every ``summary.json`` under DIR into ``DIR/summary.csv`` (a run reached
twice, through a symbolic link, once).

A run is what it says: before anything starts (or is printed), every finished folder of the grid
is checked against the grid's command (``mismatch``: the options the command passes, compared
with the folder's config.json). A folder holding a run with other settings (a 4096-step run in a
1M-step grid) is refused by name, never counted as done, never run over, and ``--summarize``
leaves it out of summary.csv, saying so. A finished run made from another demo file than the one
shipped now for its task (``stale``: the sha256 in its config.json, or none recorded) is run
again from scratch (``--overwrite``; the old result stays in git's history), so a grid whose demo
file was remade is brought up to date by its own command. The grid itself (envs with shipped demonstrations, algos,
shapes, numbers, no value twice) is checked first (``validate.check_grid``).
"""
from __future__ import annotations

import glob
import itertools
import os
import shlex
import signal
import subprocess
import sys
import time

from .. import __version__
from ..imitation.config import default_subsample, OBS_NORMS
from ..io.limits import check_choice, check_int, MAX_WORKERS
from ..io.files import distinct_paths, not_an_option, portable_path, read_json, write_csv, write_json
from .provenance import code_commit, shipped_sha256
from .resume import saved_setting
from .run_files import CHECKPOINT
from .locks import locked, release, try_lock
from .runfolder import in_use
from .validate import check_grid, check_out_folder, check_run_record
from ..rl.training import TrainingInterrupted


def run_name(env: str, algo: str, shape: str | None, num_trajs: int, seed: int, fixed_horizon: bool = False) -> str:
    tag = algo if algo != "wdail" else f"wdail-{shape}"
    return os.path.join(env, f"{tag}-n{num_trajs}-s{seed}" + ("-fh" if fixed_horizon else ""))


def grid(envs, algos, shapes, num_trajs, seeds, steps, out, subsample=None, fixed_horizon=False, extra=(),
         critic_loss=None, reward_input=None, critic_epochs=None, obs_norm=None, workers=None, num_envs=None):
    """[(folder, argv), ...] for every run of the grid (shapes apply to wdail only). ``subsample``
    None: each task's default (``config.default_subsample``), written into every run's command.
    ``workers``: each wdail / gail run's rollout worker processes (None: train's default, 1)."""
    runs, out = [], not_an_option(out)  # a folder '-runs' would be read by each train as an option
    for env, algo, n, seed in itertools.product(envs, algos, num_trajs, seeds):
        for shape in (shapes if algo == "wdail" else [None]):
            folder = os.path.join(out, run_name(env, algo, shape, n, seed, fixed_horizon))
            k = default_subsample(env) if subsample is None else subsample
            argv = ["train", "--algo", algo, "--env", env, "--num-trajs", str(n), "--subsample", str(k),
                    "--seed", str(seed), "--out", folder]
            if algo != "bc":
                argv += ["--steps", str(steps)]
            if shape:
                argv += ["--reward-shape", shape]
            if fixed_horizon:
                argv += ["--fixed-horizon"]
            if critic_loss and algo == "wdail":
                argv += ["--critic-loss", critic_loss]
            if reward_input and algo == "wdail":
                argv += ["--reward-input", reward_input]
            if critic_epochs is not None and algo != "bc":
                argv += ["--critic-epochs", str(critic_epochs)]
            if obs_norm is not None and algo != "bc":
                argv += ["--obs-norm", obs_norm]
            if num_envs is not None and algo != "bc":
                argv += ["--num-envs", str(num_envs)]
            if workers is not None and algo != "bc":
                argv += ["--workers", str(workers)]
            runs.append((folder, argv + list(extra)))
    return runs


def command_line(envs, algos, shapes, num_trajs, seeds, steps, jobs, out, subsample=None, fixed_horizon=False,
                 critic_loss=None, reward_input=None, critic_epochs=None, obs_norm=None, workers=None,
                 num_envs=None) -> str:
    """The ``python -m wdail_np sweep`` command line of a grid (``subsample`` None: left at its default)."""
    argv = ["python", "-m", "wdail_np", "sweep", "--envs", *envs, "--algos", *algos, "--shapes", *shapes,
            "--num-trajs", *map(str, num_trajs), "--seeds", *map(str, seeds), "--steps", str(steps)]
    argv += ["--subsample", str(subsample)] if subsample is not None else []
    argv += ["--jobs", str(jobs), "--out", out]
    argv += ["--fixed-horizon"] if fixed_horizon else []
    argv += ["--critic-loss", critic_loss] if critic_loss else []
    argv += ["--reward-input", reward_input] if reward_input else []
    argv += ["--critic-epochs", str(critic_epochs)] if critic_epochs is not None else []
    argv += ["--obs-norm", obs_norm] if obs_norm is not None else []
    argv += ["--num-envs", str(num_envs)] if num_envs is not None else []
    argv += ["--workers", str(workers)] if workers is not None else []
    return shlex.join(argv)


def is_done(folder: str) -> bool:
    return os.path.exists(os.path.join(folder, "summary.json"))


def stale(folder: str) -> str | None:
    """For a finished run made from another demo file than the one shipped now for its task: what
    its record says (None: made from the shipped file, or not finished, or no such task)."""
    if not is_done(folder):
        return None
    try:
        cfg = read_json(os.path.join(folder, "config.json"), "config.json")
    except (OSError, ValueError):
        return None  # an unreadable record is mismatch()'s to report
    now = shipped_sha256(str(cfg.get("env_id", "")))
    have = cfg.get("demos_sha256")
    if now is None or have == now:
        return None
    return (f"made from demo file sha256 {have[:12]}..., the file shipped now is {now[:12]}..." if have
            else "its record names no demo file sha256")


def run_argv(folder: str, argv: list[str]) -> list[str]:
    """The train command of a pending run: ``--resume`` if it left a checkpoint, else ``--overwrite``
    (always for a stale run: a checkpoint it left belongs to the old data)."""
    if not is_done(folder) and os.path.exists(os.path.join(folder, CHECKPOINT)) and os.path.exists(os.path.join(folder, "config.json")):
        return [*argv, "--resume", folder]
    return [*argv, "--overwrite"]


_INTS = ("num_trajs", "subsample", "seed", "steps", "critic_epochs", "num_envs", "workers")


def grid_settings(argv: list[str]) -> dict:
    """The settings a grid's ``train`` command passes ({option: value}; --out left out)."""
    out, i = {}, 1
    while i < len(argv):
        flag = argv[i]
        if flag == "--fixed-horizon":
            out["fixed_horizon"] = True
            i += 1
            continue
        opt, value = flag[2:].replace("-", "_"), argv[i + 1]
        if opt != "out":
            out[opt] = int(value) if opt in _INTS else value
        i += 2
    return out


def mismatch(folder: str, argv: list[str]) -> str | None:
    """None if the run in ``folder`` was made with the settings ``argv`` passes; else what differs."""
    try:
        saved = read_json(os.path.join(folder, "config.json"), "config.json")
        check_run_record(saved, os.path.join(folder, "config.json"))
    except (OSError, ValueError) as e:
        return f"its record cannot be read: {e}"
    want = grid_settings(argv)
    want.setdefault("fixed_horizon", False)
    diffs = []
    for opt, value in want.items():
        have = saved_setting(saved, opt)
        if opt == "fixed_horizon":
            have = bool(have)
        if have != value:
            diffs.append(f"--{opt.replace('_', '-')} {have} (the grid has {value})")
    return "; ".join(diffs) or None


def mismatched(runs) -> list[tuple[str, str]]:
    """[(folder, what differs)] for the grid's finished folders whose run has other settings."""
    return [(f, m) for f, a in runs if is_done(f) for m in [mismatch(f, a)] if m]


def grid_runs(args) -> list:
    """The grid of a parsed ``sweep`` command line (argparse's namespace)."""
    return grid(args.envs, args.algos, args.shapes, args.num_trajs, args.seeds, args.steps, args.out, args.subsample,
                args.fixed_horizon, critic_loss=args.critic_loss, reward_input=getattr(args, "reward_input", None),
                critic_epochs=getattr(args, "critic_epochs", None), obs_norm=getattr(args, "obs_norm", None),
                workers=getattr(args, "workers", None), num_envs=getattr(args, "num_envs", None))


def check_summarizable(out: str) -> None:
    """``sweep --summarize --out DIR`` names a sweep's folder with a finished run under it: a run folder (a
    typo for its parent, or a run still being trained) or a folder without runs got an empty summary.csv,
    written into it without a word."""
    if not os.path.isdir(out):
        raise ValueError(f"sweep --out {out!r}: no such folder (nothing to summarise)")
    if os.path.lexists(os.path.join(out, "config.json")):
        raise ValueError(f"sweep --out {out!r} is a run folder (it holds config.json), not a sweep's folder: pass the "
                         "folder the sweep's --out named (nothing was written)")
    if not glob.glob(os.path.join(glob.escape(out), "**", "summary.json"), recursive=True):
        raise ValueError(f"sweep --out {out!r} holds no finished run (no summary.json under it): nothing to "
                         "summarise (nothing was written); check --out")


def summarize(out: str, runs=None) -> str:
    """Every summary.json under ``out`` into ``out/summary.csv``; with ``runs`` (the grid), a
    grid folder whose run has other settings is left out, with a note on stderr."""
    if not os.path.isdir(out):
        raise ValueError(f"sweep --out {out!r}: no such folder (nothing to summarise)")
    skip = {os.path.realpath(f): m for f, m in mismatched(runs or [])}
    rows = []
    found, repeated = distinct_paths(os.path.dirname(p) for p in
                                       sorted(glob.glob(os.path.join(out, "**", "summary.json"), recursive=True)))
    for again, first in repeated:  # the same run through a symbolic link
        print(f"note: {again!r} is the run {first!r} again: counted once", file=sys.stderr)
    for folder in found:
        path = os.path.join(folder, "summary.json")
        if os.path.realpath(folder) in skip:
            print(f"note: not summarised: {folder!r} holds a run with other settings than the grid's "
                  f"({skip[os.path.realpath(folder)]})", file=sys.stderr)
            continue
        s = read_json(path, "summary.json")
        s["run"] = os.path.relpath(os.path.dirname(path), out)
        rows.append({k: v for k, v in s.items() if not isinstance(v, (dict, list))})
    dest = os.path.join(out, "summary.csv")
    write_csv(dest, rows)
    return dest


POLL_SECONDS = 2.0
CLAIM = ".wdail_np.sweep.lock"
"""In a cell's folder while a sweep runs that cell (``locks``): a second sweep on the same --out skips it."""
RECORD = "sweep_commands.json"


def record_command(out: str, entry: dict) -> None:
    """Append ``entry`` to ``DIR/sweep_commands.json`` under its lock: read, append, write a whole new
    file and rename it over the old (``write_json``), so two sweeps starting at once both land in it
    and a reader never sees half a file. A record that is not a JSON list is refused, unchanged."""
    record = os.path.join(out, RECORD)
    os.makedirs(out, exist_ok=True)
    with locked(os.path.join(out, "." + RECORD + ".lock"), f"{record!r}"):
        history = read_json(record, RECORD, kind=list) if os.path.lexists(record) else []
        write_json(record, history + [entry])


def start_cell(folder: str, argv: list[str], log):
    """Start the train run of one cell unless it is finished or held: (process, start time, its
    log file), or None when skipped. The cell is claimed first (``CLAIM``, one sweep at a time); the
    claim is held until the run ends, and its ``train.log`` is written by that run alone."""
    os.makedirs(folder, exist_ok=True)
    claim = os.path.join(folder, CLAIM)
    holder = try_lock(claim)
    if holder is not None:
        log(f"  skipped {folder}: another sweep (process {holder.get('pid')}) runs it")
        return None
    try:
        if is_done(folder) and not stale(folder):  # another sweep on the same --out ran it meanwhile
            log(f"  skipped {folder}: finished meanwhile")
            release(claim)
            return None
        holder = in_use(folder)
        if holder is not None:  # a train started by hand (or by another sweep's command list) runs it
            log(f"  skipped {folder}: in use by process {holder.get('pid')} (another sweep runs it)")
            release(claim)
            return None
        cmd = run_argv(folder, argv)
        logf = open(os.path.join(folder, "train.log"), "a" if "--resume" in cmd else "w")
        p = subprocess.Popen([sys.executable, "-m", "wdail_np", *cmd], stdout=logf, stderr=subprocess.STDOUT)
    except BaseException:
        release(claim)
        raise
    log(f"  started {folder}")
    return p, time.time(), logf


def taken_by_another(folder: str) -> bool:
    """A run that did not finish here because another process holds its folder or finished it."""
    return in_use(folder) is not None or (is_done(folder) and not stale(folder))


def sweep_main(envs, algos, shapes, num_trajs, seeds, steps, jobs, out, subsample=None, fixed_horizon=False,
               print_commands=False, log=print, critic_loss=None, reward_input=None, critic_epochs=None,
               obs_norm=None, workers=None, num_envs=None) -> int:
    check_out_folder("--out", out)
    check_grid(envs, algos, shapes, num_trajs, seeds, steps, subsample, jobs, critic_epochs)  # before any run starts
    if obs_norm is not None:
        check_choice("--obs-norm", obs_norm, OBS_NORMS)  # an unknown name is refused here, not in every run
    if workers is not None:
        check_int("--workers", workers, 1, MAX_WORKERS)
    runs = grid(envs, algos, shapes, num_trajs, seeds, steps, out, subsample, fixed_horizon, critic_loss=critic_loss,
                reward_input=reward_input, critic_epochs=critic_epochs, obs_norm=obs_norm, workers=workers,
                num_envs=num_envs)
    bad = mismatched(runs)
    if bad:
        more = f" ({len(bad) - 1} more such folder(s))" if len(bad) > 1 else ""
        raise ValueError(f"sweep: {bad[0][0]!r} holds a finished run with other settings ({bad[0][1]}){more}; it is "
                         "neither counted nor run over: move it away, or choose another --out")
    old_data = {f: why for f, _ in runs for why in [stale(f)] if why}  # finished from a demo file no longer shipped
    pending = [(f, a) for f, a in runs if not is_done(f) or f in old_data]
    if print_commands:
        for folder, argv in pending:
            print(shlex.join([sys.executable, "-m", "wdail_np", *run_argv(folder, argv)]))
        return 0
    # --out as the repository sees it (by its name alone when outside): no machine path in the record
    cmd = command_line(envs, algos, shapes, num_trajs, seeds, steps, jobs, not_an_option(portable_path(out)),
                       subsample,
                       fixed_horizon, critic_loss, reward_input, critic_epochs, obs_norm, workers, num_envs)
    record_command(out, {"command": cmd, "version": __version__, "code_commit": code_commit(),
                         "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                         "runs": [os.path.relpath(f, out) for f, _ in runs]})
    log(f"sweep: {len(runs)} runs, {len(runs) - len(pending)} finished, {len(pending)} to go, {jobs} at a time -> {out}")
    if old_data:
        first = next(iter(old_data))
        log(f"sweep: {len(old_data)} of the {len(pending)} to go finished before from another demo file than the one "
            f"shipped now and run again (e.g. {os.path.relpath(first, out)}: {old_data[first]})")
    running: list[tuple[str, subprocess.Popen, float, object]] = []
    failed = []
    queue = list(pending)
    stopped = []  # the signal that stops this sweep (SIGTERM; Ctrl-C is a KeyboardInterrupt)

    def on_term(signum, frame):
        stopped.append(signum)
        raise KeyboardInterrupt

    with _signal_handler(signal.SIGTERM, on_term):
        try:
            return _run_queue(queue, running, failed, jobs, out, runs, log)
        except KeyboardInterrupt:
            _stop_runs(running, bool(stopped), log)
            name = "SIGTERM" if stopped else "Ctrl-C"
            raise TrainingInterrupted(
                f"sweep stopped ({name}): the runs it had started have stopped (wdail and gail ones with a checkpoint); "
                "run the same "
                "command again to continue the grid", stopped[0] if stopped else signal.SIGINT) from None
        finally:  # the cells this sweep holds are let go once their runs have ended
            for folder, p, _, logf in running:
                logf.close()
                release(os.path.join(folder, CLAIM))


class _signal_handler:
    """``signal.signal(signum, handler)`` while active, from the main thread only (elsewhere, and where
    the system has no such signal, nothing changes)."""

    def __init__(self, signum, handler):
        self.signum, self.handler, self.old = signum, handler, None

    def __enter__(self):
        try:
            self.old = signal.signal(self.signum, self.handler)
        except (ValueError, OSError):  # not the main thread
            self.old = None
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(self.signum, self.old)


def _stop_runs(running, forward: bool, log) -> None:
    """The runs still going when the sweep is stopped: with ``forward`` (a SIGTERM sent to the sweep
    alone) each is sent SIGTERM, which finishes its iteration and saves a checkpoint; Ctrl-C reached
    them already (the terminal signals the whole process group). Each is waited for, so no run
    outlives the sweep unseen; a second Ctrl-C here reaches them too and stops them at once."""
    for folder, p, _, _ in running:
        if forward and p.poll() is None:
            try:
                p.send_signal(signal.SIGTERM)
            except OSError:
                pass
    for folder, p, _, _ in running:
        try:
            p.wait()
        except KeyboardInterrupt:  # a second Ctrl-C: they got it too and stop at once
            p.wait()
        log(f"  stopped {folder} (exit code {p.returncode}): resumed by the next run of this sweep")


def _run_queue(queue, running, failed, jobs, out, runs, log) -> int:
    """Start and watch the runs of ``queue``, ``jobs`` at a time (``sweep_main``'s loop)."""
    while queue or running:
        while queue and len(running) < jobs:
            folder, argv = queue.pop(0)
            started = start_cell(folder, argv, log)
            if started is not None:
                running.append((folder, *started))
        time.sleep(POLL_SECONDS)
        for item in list(running):
            folder, p, t0, logf = item
            if p.poll() is None:
                continue
            running.remove(item)
            logf.close()
            release(os.path.join(folder, CLAIM))
            left = len(queue) + len(running)
            if p.returncode == 0 and is_done(folder):
                log(f"  finished {folder} in {time.time() - t0:.0f} s ({left} left)")
            elif taken_by_another(folder):
                log(f"  skipped {folder}: another process took it meanwhile ({left} left)")
            else:
                failed.append(folder)
                log(f"  FAILED {folder} in {time.time() - t0:.0f} s ({left} left)")
    log(f"summary: {summarize(out, runs)}")
    if failed:
        log(f"{len(failed)} run(s) failed; see train.log in: {', '.join(failed)}")
        return 1
    return 0
