"""``scod-bench`` command line: one module per command group, each parser next to its command.

Library code raises; only this package prints and exits.
"""

from __future__ import annotations

import argparse
import sys
import time

from scod_bench.core.errors import ScodError

from . import dataset, learning, scoring, simulate, tools
from .common import OneLineParser

DESCRIPTION = ("Generate, score and compare SC-experiments for the SCOD benchmark "
               "(SAPIEN + ManiSkill3, Fetch).")
GROUPS = (simulate, dataset, scoring, learning, tools)  # --help lists the commands in this order


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="scod-bench", description=DESCRIPTION)
    sub = p.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.time()
    try:
        rc = args.func(args)
    except ScodError as exc:
        print(f"scod-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    if args.command not in ("doctor", "leaderboard"):
        print(f"done in {time.time() - t0:.1f} s", file=sys.stderr)
    return rc
