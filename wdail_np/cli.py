"""Command line: ``python -m wdail_np <command> ...``. Each command lives in its own module;
this file only parses arguments and dispatches."""
from __future__ import annotations

import argparse
import sys


def _gradcheck(args) -> int:
    from .checks import main
    return main(seed=args.seed)


def _expert(args) -> int:
    from .experts import expert_main
    return expert_main(args.env, args.steps, args.seed, args.out, episodes=args.episodes)


def _train(args) -> int:
    from .train import train_main
    train_main(args.algo, args.env, args.out, reward_shape=args.reward_shape, num_trajs=args.num_trajs,
               subsample=args.subsample, steps=args.steps, seed=args.seed, demos=args.demos,
               overwrite=args.overwrite, **({"eval_every": args.eval_every} if args.eval_every else {}),
               **({"fixed_horizon": True} if args.fixed_horizon else {}))
    return 0


def _evaluate(args) -> int:
    import json
    from .commands import evaluate_main
    print(json.dumps(evaluate_main(args.policy, args.episodes, args.seed, args.gif, args.env)))
    return 0


def _plot(args) -> int:
    from .commands import plot_main
    r = plot_main(args.dirs, args.out)
    print(f"wrote {r['figure']}: " + ", ".join(f"{k} ({n} seed{'s' if n > 1 else ''})" for k, n in r["configurations"].items()))
    return 0


def _demo(args) -> int:
    from .commands import demo_main
    demo_main(args.out, args.steps, args.seed)
    return 0


def _bench(args) -> int:
    import json
    from .bench import bench_main
    r = bench_main(args.env, args.iterations)
    if args.json:
        from .runlog import write_json
        write_json(args.json, r)
    return 0


def _sweep(args) -> int:
    from .sweep import summarize, sweep_main
    if args.summarize:
        print(f"wrote {summarize(args.out)}")
        return 0
    return sweep_main(args.envs, args.algos, args.shapes, args.num_trajs, args.seeds, args.steps, args.jobs, args.out,
                      subsample=args.subsample, fixed_horizon=args.fixed_horizon, print_commands=args.print_commands)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m wdail_np", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    g = sub.add_parser("gradcheck", help="check every hand-written gradient against finite differences")
    g.add_argument("--seed", type=int, default=0)
    g.set_defaults(func=_gradcheck)

    e = sub.add_parser("expert", help="train a PPO expert on the true reward and record demonstrations")
    e.add_argument("--env", required=True, help="gymnasium id, e.g. Hopper-v5")
    e.add_argument("--steps", type=int, required=True, help="PPO environment steps")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", required=True, help="demo file to write (.npz)")
    e.add_argument("--episodes", type=int, default=50, help="expert episodes to record")
    e.set_defaults(func=_expert)

    t = sub.add_parser("train", help="imitate an expert with WDAIL, GAIL or BC")
    t.add_argument("--algo", required=True, help="wdail, gail or bc")
    t.add_argument("--env", required=True, help="gymnasium id, e.g. Hopper-v5")
    t.add_argument("--reward-shape", default="exp", help="WDAIL reward shape (see rewards.py)")
    t.add_argument("--num-trajs", type=int, default=4, help="expert trajectories to imitate")
    t.add_argument("--subsample", type=int, default=20, help="keep every k-th expert pair")
    t.add_argument("--steps", type=int, default=None,
                   help="env steps (wdail, gail; default 1000000) or gradient steps (bc; default 10000)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--demos", default=None, help="demo file (default: the one shipped for --env)")
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--eval-every", type=int, default=None, help="env steps between evaluations")
    t.add_argument("--fixed-horizon", action="store_true", help="train without termination (survival-bias study)")
    t.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    t.set_defaults(func=_train)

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

    from .commands import DEMO_STEPS
    d = sub.add_parser("demo", help="the main job: WDAIL (exp) from 4 shipped Hopper-v5 trajectories")
    d.add_argument("--out", default="runs/demo")
    d.add_argument("--steps", type=int, default=DEMO_STEPS)
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=_demo)

    b = sub.add_parser("bench", help="WDAIL loop steps/s next to the raw env step rate")
    b.add_argument("--env", default="Hopper-v5")
    b.add_argument("--iterations", type=int, default=5)
    b.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    b.set_defaults(func=_bench)

    sw = sub.add_parser("sweep", help="a resumable grid of train runs, J processes at a time")
    sw.add_argument("--envs", nargs="+", default=["Hopper-v5"])
    sw.add_argument("--algos", nargs="+", default=["wdail"])
    sw.add_argument("--shapes", nargs="+", default=["exp"], help="reward shapes (wdail runs)")
    sw.add_argument("--num-trajs", nargs="+", type=int, default=[4])
    sw.add_argument("--seeds", nargs="+", type=int, default=[0])
    sw.add_argument("--steps", type=int, default=1_000_000)
    sw.add_argument("--subsample", type=int, default=20)
    sw.add_argument("--fixed-horizon", action="store_true")
    sw.add_argument("--jobs", type=int, default=2)
    sw.add_argument("--out", required=True)
    sw.add_argument("--print-commands", action="store_true", help="print pending train commands and exit")
    sw.add_argument("--summarize", action="store_true", help="collect summary.json files into DIR/summary.csv")
    sw.set_defaults(func=_sweep)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError, FloatingPointError) as e:
        # bad input or a diverged run: one line naming the problem, no traceback
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
