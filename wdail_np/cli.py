"""Command line: ``python -m wdail_np <command> ...``. Each command lives in its own module;
this file only parses arguments and dispatches."""
from __future__ import annotations

import argparse
import sys


def _gradcheck(args) -> int:
    from .checks import main
    return main(seed=args.seed)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m wdail_np", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    g = sub.add_parser("gradcheck", help="check every hand-written gradient against finite differences")
    g.add_argument("--seed", type=int, default=0)
    g.set_defaults(func=_gradcheck)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
