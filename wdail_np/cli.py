"""Command line: ``python -m wdail_np <command> ...``. Each command lives in its own module
(``experiments`` and ``experiments.experts``); this file only parses arguments and dispatches."""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys

from .experiments.bench import bench_main
from .experiments.evaluate_plot_demo import demo_main, DEMO_STEPS, DEMO_WORKERS, evaluate_main, missing_part, plot_main
from .experiments.gradchecks import gradcheck_main
from .experiments.grids import grids_main
from .experiments.horizons import horizons_main
from .experiments.report import CLAIMS_MD, FIGURES, report_main
from .experiments.benchmark import ALGO_FOLDERS, benchmark_main
from .experiments.sweep import check_summarizable, grid_runs, summarize, sweep_main
from .experiments.validate import validate_args
from .experiments.resume import resume_run
from .experiments.train import DEFAULT_CHECKPOINT_EVERY, train_main, TrainingInterrupted
from .imitation.config import ALGOS, DEFAULT_OBS_NORM, ImitationConfig, OBS_NORMS
from .imitation.adversary_losses import CRITIC_LOSSES
from .imitation.rewards import REWARD_INPUTS
from .experiments.experts import expert_main
from .io.files import os_error_text, write_json
from .experiments.overrides import guarded
from .teaching.homework.gradebook import grade_class
from .teaching.homework.gradescope import build_bundle
from .teaching.homework.sandbox import DEFAULT_TIMEOUT
from .teaching.homework.workspace import DEFAULT_WORKSPACE, grade, init as homework_init, load_workspace, \
    TRAINING_FUNCTIONS, check_timeout, workspace_files


def _gradcheck(args) -> int:
    return gradcheck_main(seed=args.seed)


def _expert(args) -> int:
    return expert_main(args.env, args.steps, args.seed, args.out, episodes=args.episodes,
                       from_policy=args.from_policy)


# train options that a resumed run must not contradict (argparse dest names)
_RUN_OPTIONS = ("algo", "env", "reward_shape", "num_trajs", "subsample", "steps", "seed", "demos", "eval_every",
                "eval_episodes", "fixed_horizon", "critic_lr", "lr", "critic_loss", "reward_input", "gp_lambda",
                "critic_epochs", "leave_out_weak", "obs_norm", "num_envs", "workers")


def _train(args) -> int:
    given = {k: getattr(args, k) for k in _RUN_OPTIONS if getattr(args, k) is not None and getattr(args, k) is not False}
    # the student's functions that pass their grade (one that fails stops here, named), each call
    # of them in the run within --homework-timeout seconds
    overrides = None
    if args.homework is None and args.homework_timeout is not None:
        raise ValueError("--homework-timeout limits the functions of --homework DIR: pass --homework too, or drop it")
    if args.homework is not None:
        limit = check_timeout(DEFAULT_TIMEOUT if args.homework_timeout is None else args.homework_timeout,
                              "--homework-timeout")
        loaded = load_workspace(args.homework, TRAINING_FUNCTIONS, timeout=limit)
        overrides = guarded(loaded, limit, workspace_files(args.homework, loaded), args.homework)
    if args.resume is not None:
        if args.overwrite:
            raise ValueError("--resume continues a run and --overwrite replaces it: pass one of them")
        if args.out is not None and os.path.abspath(args.out) != os.path.abspath(args.resume):
            raise ValueError(f"--out {args.out!r} and --resume {args.resume!r} name different folders")
        resume_run(args.resume, checkpoint_every=args.checkpoint_every, overrides=overrides, **given)
        return 0
    missing = [f"--{n}" for n in ("algo", "env", "out") if getattr(args, n) is None]
    if missing:
        raise ValueError(f"train needs {', '.join(missing)} (or --resume DIR to continue a run)")
    kw = {("env_id" if k == "env" else k): v for k, v in given.items()}
    if args.checkpoint_every is not None:
        kw["checkpoint_every"] = args.checkpoint_every
    train_main(out=args.out, overwrite=args.overwrite, overrides=overrides, **kw)
    return 0


def _homework(args) -> int:
    if args.action == "gradescope":
        print(build_bundle(args.out, points=args.points, timeout=args.timeout))
        return 0
    homework_init(args.dir)
    return 0


def _grade(args) -> int:
    seed = "random" if args.seed is None else args.seed
    if len(args.dir) == 1 and args.csv is None and not glob.has_magic(args.dir[0]) and args.jobs == 1 \
            and args.points is None and args.class_timeout is None:
        results = grade(args.dir[0], args.chapter, timeout=args.timeout, seed=seed)  # one workspace: its card
    else:
        book = grade_class(args.dir, args.chapter, args.csv, args.timeout, log=lambda s: print(s, flush=True),
                           seed=seed, jobs=args.jobs, class_timeout=args.class_timeout, points=args.points)
        results = [r for rs in book.values() for r in rs]
    return 1 if any(r.status == "fail" for r in results) else 0


def _evaluate(args) -> int:
    print(json.dumps(evaluate_main(args.policy, args.episodes, args.seed, args.gif, args.env)))
    return 0


def _plot(args) -> int:
    r = plot_main(args.dirs, args.out)
    print(f"wrote {r['figure']}: " + ", ".join(f"{k} ({n} seed{'s' if n > 1 else ''})" for k, n in r["configurations"].items()))
    return 0


def _demo(args) -> int:
    demo_main(args.out, args.steps, args.seed, overwrite=args.overwrite, workers=args.workers)
    return 0


def _bench(args) -> int:
    r = bench_main(args.env, args.iterations, workers=args.workers)
    if args.json:
        write_json(args.json, r)
    return 0


def _sweep(args) -> int:
    if args.summarize:
        check_summarizable(args.out)
        print(f"wrote {summarize(args.out, grid_runs(args))}")
        return 0
    return sweep_main(args.envs, args.algos, args.shapes, args.num_trajs, args.seeds, args.steps, args.jobs, args.out,
                      subsample=args.subsample, fixed_horizon=args.fixed_horizon, print_commands=args.print_commands,
                      critic_loss=args.critic_loss, reward_input=args.reward_input, critic_epochs=args.critic_epochs,
                      obs_norm=args.obs_norm, num_envs=args.num_envs, workers=args.workers)


def _report(args) -> int:
    return report_main(args.figures, args.claims, readme=args.readme)


def _benchmark(args) -> int:
    return benchmark_main(readme=args.readme, candidate=args.candidate, algo=args.algo, reevaluate=args.reevaluate,
                          jobs=args.jobs)


def _grids(args) -> int:
    return grids_main()


def _horizons(args) -> int:
    return horizons_main(args.out)


def _to_null() -> None:
    """stdout pointed at the null device: the exit's flush neither fails again nor prints "Exception ignored"."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


class _Parser(argparse.ArgumentParser):
    """argparse, with its refusals as everything else's: one line on stderr, exit code 2."""

    def error(self, message):
        self.exit(2, f"error: {message} (see: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The command line: one subcommand per job, added in the order ``--help`` lists them."""
    p = _Parser(prog="python -m wdail_np", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    for add in (_add_checks_and_experts, _add_train, _add_run_tools, _add_bench, _add_sweep, _add_results,
                _add_homework):
        add(sub)
    return p


def _add_checks_and_experts(sub) -> None:
    """``gradcheck`` and ``expert``."""
    g = sub.add_parser("gradcheck", help="check every hand-written gradient against finite differences")
    g.add_argument("--seed", type=int, default=0)
    g.set_defaults(func=_gradcheck)

    e = sub.add_parser("expert", help="train a PPO expert on the true reward and record demonstrations")
    e.add_argument("--env", required=True, help="gymnasium id, e.g. Hopper-v5")
    e.add_argument("--steps", type=int, default=None, help="PPO environment steps (needed unless --from-policy)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", required=True, help="demo file to write (.npz)")
    e.add_argument("--episodes", type=int, default=50, help="expert episodes to ship (default 50)")
    e.add_argument("--from-policy", default=None, metavar="FILE",
                   help="skip training: record from this expert (a demo file's stored expert, or a policy.npz)")
    e.set_defaults(func=_expert)


def _add_train(sub) -> None:
    """``train``: WDAIL, GAIL or BC into a run folder, or ``--resume`` one."""
    t = sub.add_parser(
        "train", help="imitate an expert with WDAIL, GAIL or BC",
        description="Imitate an expert with WDAIL, GAIL or BC; writes config.json, progress.csv, policy.npz, "
                    "summary.json and (wdail, gail) checkpoint.npz into --out. A checkpoint is written atomically "
                    f"at the start, every --checkpoint-every iterations (default {DEFAULT_CHECKPOINT_EVERY}), on "
                    "Ctrl-C and at the end. Ctrl-C finishes the current iteration, saves a checkpoint and prints "
                    "the command that resumes (a second Ctrl-C stops at once); 'train --resume DIR' continues the "
                    "run in DIR with its saved settings and gives the same result as an uninterrupted run. A bc run "
                    "keeps no checkpoint; --resume runs it again from the start.")
    t.add_argument("--algo", choices=ALGOS, default=None, help="wdail, gail or bc")
    t.add_argument("--env", default=None, help="gymnasium id, e.g. Hopper-v5")
    t.add_argument("--reward-shape", default=None, help="WDAIL reward shape (see rewards.py; default exp)")
    t.add_argument("--num-trajs", type=int, default=None, help="expert trajectories to imitate (default 4)")
    t.add_argument("--subsample", type=int, default=None, help="keep every k-th expert pair (default 20; Walker2d-v5: 1, every pair)")
    t.add_argument("--steps", type=int, default=None,
                   help="env steps (wdail, gail; default 1000000) or gradient steps (bc; default 10000)")
    t.add_argument("--seed", type=int, default=None, help="default 0")
    t.add_argument("--demos", default=None, help="demo file (default: the one shipped for --env)")
    t.add_argument("--out", default=None, help="output folder")
    t.add_argument("--eval-every", type=int, default=None, help="env steps between evaluations (default 50000)")
    t.add_argument("--eval-episodes", type=int, default=None, help="episodes per evaluation (default 10)")
    t.add_argument("--lr", type=float, default=None, help="policy learning rate (PPO default 3e-4, bc 1e-3)")
    t.add_argument("--critic-lr", type=float, default=None, help="critic / discriminator learning rate (default 1e-3)")
    t.add_argument("--fixed-horizon", action="store_true", help="train without termination (survival-bias study)")
    t.add_argument("--critic-loss", choices=CRITIC_LOSSES, default=None,
                   help="WDAIL critic: 'wd' = Eq. 11 with means for its sums (default); 'tanh_wd' = tanh(D) in the Wasserstein "
                        "term only, as the authors' code")
    t.add_argument("--reward-input", choices=REWARD_INPUTS, default=None,
                   help="what the WDAIL reward shape reads: 'standardized' = D standardised over each rollout "
                        "(default), 'raw' = D itself, as the paper")
    t.add_argument("--gp-lambda", type=float, default=None,
                   help="gradient-penalty weight of the WDAIL critic and the GAIL discriminator (Eq. 13; default 10; "
                        "0 for classic GAIL without a penalty)")
    t.add_argument("--critic-epochs", type=int, default=None,
                   help="critic passes over each rollout after the warm-up (default 5: 5 x 2048 / 128 = 80 Adam "
                        "steps per iteration; 0 freezes the critic after the warm-up)")
    t.add_argument("--leave-out-weak", type=float, default=None, metavar="R",
                   help="leave out a picked expert trajectory whose return above the random policy's is below R x "
                        "the picks' median, while such picks are fewer than half (default 0.5; 0 keeps every pick)")
    t.add_argument("--obs-norm", choices=tuple(OBS_NORMS), default=None,
                   help="observation statistics of the policy, value net and critic (wdail, gail): 'running' = "
                        "updated every iteration, 'frozen' = only over the first 10 iterations, as the authors' code, "
                        "'frozen_expert' = those 10 iterations and the expert's states at an equal share, "
                        "'frozen_critic_expert' = 'frozen' for the policy and the value net, the expert's states "
                        f"added at that share for the critic only (default {DEFAULT_OBS_NORM})")
    t.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    t.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the run in DIR from DIR/checkpoint.npz with DIR/config.json's settings")
    t.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help=f"iterations between checkpoints (default {DEFAULT_CHECKPOINT_EVERY}; "
                        "0: only at the start, on Ctrl-C and at the end)")
    t.add_argument("--num-envs", type=int, default=None, metavar="N",
                   help=f"rollout streams: each rollout of T steps is N streams of T/N steps, each an env with its own "
                        f"action noise (default {ImitationConfig.num_envs}; another N is another run)")
    t.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes that step the rollout streams, from 1 (default: the main process) to --num-envs; "
                        "execution only: any N gives the same numbers")
    t.add_argument("--homework", default=None, metavar="DIR",
                   help="use the functions implemented in the homework workspace DIR (double backprop, critic loss, "
                        "GAE, PPO's surrogate and log-prob backward; BC's loss) in place of the package's; refused if "
                        "one fails its grade")
    t.add_argument("--homework-timeout", type=float, default=None, metavar="SECONDS",
                   help=f"with --homework: time limit of each function's grading and of each call of it in the run "
                        f"(default {DEFAULT_TIMEOUT:g})")
    t.set_defaults(func=_train)


def _add_run_tools(sub) -> None:
    """``evaluate``, ``plot`` and ``demo``."""
    v = sub.add_parser("evaluate", help="deterministic return (and normalised score) of a saved policy")
    v.add_argument("--policy", required=True, help="policy.npz")
    v.add_argument("--episodes", type=int, default=10)
    v.add_argument("--seed", type=int, default=10_000)
    v.add_argument("--env", default=None, help="override the env recorded in the policy")
    v.add_argument("--gif", default=None, help="also render 300 steps into this GIF")
    v.set_defaults(func=_evaluate)

    pl = sub.add_parser("plot", help="learning curves of one or more run folders")
    pl.add_argument("dirs", nargs="+", help="run folders (each with progress.csv)")
    pl.add_argument("--out", required=True, help="PNG to write")
    pl.set_defaults(func=_plot)

    d = sub.add_parser("demo", help="the main job: WDAIL (exp) from 4 shipped Hopper-v5 trajectories")
    d.add_argument("--out", default="runs/demo")
    d.add_argument("--steps", type=int, default=DEMO_STEPS)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--overwrite", action="store_true",
                   help="replace a train run already in --out (an earlier demo is always replaced)")
    d.add_argument("--workers", type=int, default=DEMO_WORKERS, metavar="N",
                   help=f"processes that step the rollout streams (see train --workers; default {DEMO_WORKERS}); "
                        "execution only: any N gives the same numbers")
    d.set_defaults(func=_demo)


def _add_bench(sub) -> None:
    """``bench``."""
    b = sub.add_parser("bench", help="WDAIL loop steps/s next to the raw env step rate")
    b.add_argument("--env", default="Hopper-v5")
    b.add_argument("--iterations", type=int, default=5)
    b.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    b.add_argument("--workers", type=int, default=None, metavar="N",
                   help="measure the WDAIL loop with 1 ... N rollout worker processes (default: the machine's cores)")
    b.set_defaults(func=_bench)


def _add_sweep(sub) -> None:
    """``sweep``: a resumable grid of train runs."""
    sw = sub.add_parser("sweep", help="a resumable grid of train runs, J processes at a time")
    sw.add_argument("--envs", nargs="+", default=["Hopper-v5"])
    sw.add_argument("--algos", nargs="+", default=["wdail"])
    sw.add_argument("--shapes", nargs="+", default=["exp"], help="reward shapes (wdail runs)")
    sw.add_argument("--num-trajs", nargs="+", type=int, default=[4])
    sw.add_argument("--seeds", nargs="+", type=int, default=[0])
    sw.add_argument("--steps", type=int, default=1_000_000)
    sw.add_argument("--subsample", type=int, default=None,
                    help="passed to train (default: each task's, 20; Walker2d-v5: 1)")
    sw.add_argument("--fixed-horizon", action="store_true")
    sw.add_argument("--critic-loss", choices=CRITIC_LOSSES, default=None, help="passed to train (wdail runs)")
    sw.add_argument("--reward-input", choices=REWARD_INPUTS, default=None, help="passed to train (wdail runs)")
    sw.add_argument("--critic-epochs", type=int, default=None, help="passed to train (wdail and gail runs)")
    sw.add_argument("--obs-norm", choices=tuple(OBS_NORMS), default=None, help="passed to train (wdail and gail runs)")
    sw.add_argument("--num-envs", type=int, default=None, metavar="N",
                    help="passed to train (wdail and gail runs): rollout streams per run (an algorithm setting)")
    sw.add_argument("--jobs", type=int, default=2)
    sw.add_argument("--workers", type=int, default=None, metavar="N",
                    help="passed to train (wdail and gail runs): rollout worker processes per run")
    sw.add_argument("--out", required=True)
    sw.add_argument("--print-commands", action="store_true", help="print pending train commands and exit")
    sw.add_argument("--summarize", action="store_true", help="collect summary.json files into DIR/summary.csv")
    sw.set_defaults(func=_sweep)


def _add_results(sub) -> None:
    """``report``, ``grids``, ``benchmark`` and ``horizons``: the experiments' results."""
    rp = sub.add_parser("report", help="the experiments' figures and the claims table from the committed runs")
    rp.add_argument("--figures", default=FIGURES, help="folder for the PNG figures")
    rp.add_argument("--claims", default=CLAIMS_MD, help="Markdown file for the claims table")
    rp.add_argument("--readme", nargs="+", default=None, metavar="FILE.md",
                    help="also copy the claims file's tables into these files' marked blocks (<!-- status:start --> "
                         "...): the results book is wdail_np/results/README.md")
    rp.set_defaults(func=_report)

    gr = sub.add_parser("grids", help="the three experiments' exact sweep commands and how far each grid has got")
    gr.set_defaults(func=_grids)

    bm = sub.add_parser("benchmark", help="the default's benchmark (5 seeds x 3 tasks x 1 and 4 trajectories): "
                                          "per-seed scores, IQM with 95 %% bootstrap CI; reads runs, trains nothing")
    bm.add_argument("--readme", nargs="+", default=None, metavar="FILE.md",
                    help="also fill these files' marked blocks (<!-- benchmark:start --> ...) from the tables: "
                         "README.md (the headline table) and wdail_np/results/README.md (the results book)")
    bm.add_argument("--candidate", default=None, metavar="FOLDER",
                    help="read a candidate's benchmark (wdail_np/results/FOLDER, e.g. robust_candidate_ce1) instead")
    bm.add_argument("--algo", choices=tuple(ALGO_FOLDERS), default="wdail",
                    help="the method: gail reads GAIL's benchmark with today's defaults (wdail_np/results/default_gail)")
    bm.add_argument("--reevaluate", action="store_true",
                    help="first score every finished run's policy.npz and policy_best.npz over 100 episodes on fresh "
                         "seeds (trains nothing; resumable: skips the policies already scored)")
    bm.add_argument("--jobs", type=int, default=1, help="with --reevaluate: policies scored at once (one per core)")
    bm.set_defaults(func=_benchmark)

    hz = sub.add_parser("horizons", help="Experiment 3's policies scored with and without termination")
    hz.add_argument("--out", default=None, help="CSV to write (default: exp3_survival_bias/horizons.csv)")
    hz.set_defaults(func=_horizons)


def _add_homework(sub) -> None:
    """``homework`` and ``grade``."""
    hw = sub.add_parser("homework", help="the homework workspace: stubs of each chapter's derivations to write")
    hw_sub = hw.add_subparsers(dest="action", required=True)
    hi = hw_sub.add_parser("init", help="copy the stubs into DIR; a file that exists is never overwritten")
    hi.add_argument("--dir", default=DEFAULT_WORKSPACE, help=f"the workspace (default {DEFAULT_WORKSPACE})")
    hi.set_defaults(func=_homework)
    hg = hw_sub.add_parser("gradescope", help="build a Gradescope autograder bundle (setup.sh, run_autograder, "
                                              "the grader) for grades that count (GRADING.md)")
    hg.add_argument("--out", required=True, metavar="ZIP", help="the bundle to write, e.g. autograder.zip")
    hg.add_argument("--points", default=None, metavar="FILE", help="points per function (JSON; default: the "
                                                                   "package's points.json)")
    hg.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                    help=f"time limit of each function (default {DEFAULT_TIMEOUT:g})")
    hg.set_defaults(func=_homework)

    gd = sub.add_parser("grade", help="grade the homework: finite differences, the reference, the classic mistakes")
    gd.add_argument("chapter", nargs="?", default=None, help="ch01, ch02, ch03, ch04, ch06 or ch09 (default: all)")
    gd.add_argument("--dir", nargs="+", default=[DEFAULT_WORKSPACE], metavar="DIR",
                    help=f"the workspace (default {DEFAULT_WORKSPACE}); several, or a glob ('class/*'), grade a "
                         "class: a line per workspace")
    gd.add_argument("--csv", default=None, metavar="FILE",
                    help="write the gradebook: FILE a row per student (points, failing cases, flags), "
                         "FILE_functions.csv a row per function, FILE_similar.csv the similar pairs")
    gd.add_argument("--seed", default=None, metavar="N",
                    help="seed of the hidden cases (default: a random one, printed; the same N draws the same cases)")
    gd.add_argument("-j", "--jobs", type=int, default=1, metavar="N", help="workspaces graded at a time (default 1)")
    gd.add_argument("--class-timeout", type=float, default=None, metavar="SECONDS",
                    help="time limit of the whole class: the workspaces not started by then are not graded")
    gd.add_argument("--points", default=None, metavar="FILE",
                    help="points per function, a JSON file you can edit (default: the package's points.json)")
    gd.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                    help=f"time limit of each function's grading and each file's import (default {DEFAULT_TIMEOUT:g})")
    gd.set_defaults(func=_grade)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)  # a malformed flag: one line, exit code 2
    try:
        validate_args(args)  # every flag, before anything on disk is touched
        return args.func(args)
    except TrainingInterrupted as e:
        # Ctrl-C / SIGTERM: what was saved and the command that resumes
        print(str(e), file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except ImportError as e:
        # an optional part that is not installed (a figure without matplotlib, a GIF without Pillow)
        if missing_part(e) is None:
            raise
        print(f"error: {args.command}: {missing_part(e)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed by its reader (| head): nothing more to say, and no one to say it to
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the exit's flush writes nowhere
        except (OSError, ValueError):
            pass
        return 141
    except OSError as e:  # a path the checks could not foresee (a disk filling up, a file changed meanwhile)
        if getattr(e, "wdail_stdout", False):  # not a file: the output itself (> /dev/full, a full disk)
            _to_null()
            print(f"error: the standard output cannot be written ({e.strerror or e}): send it where it can be "
                  "written (> FILE on a disk with space), or to the null device", file=sys.stderr)
            return 2
        print(f"error: {os_error_text(e)}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError, FloatingPointError) as e:
        # bad input or a diverged run: one line naming the problem, no traceback
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
