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
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
