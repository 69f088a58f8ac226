"""Command-line interface ``afford-sim``: the parser and the entry point.

Every subcommand lives in a module of :mod:`afford_sim.commands` (listed, in help order, by
:data:`afford_sim.commands.COMMAND_MODULES`). The CLI and those modules are the only code that
prints. User errors (any :class:`~afford_sim.errors.AffordSimError`) end with one line on stderr
and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence
from typing import NoReturn

from afford_sim._version import __version__
from afford_sim.commands import COMMAND_MODULES
from afford_sim.errors import AffordSimError

__all__ = ["main"]

log = logging.getLogger(__name__)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="afford-sim",
        description="Interaction-tensor affordance detection: what can I do here?",
    )
    parser.add_argument("--version", action="version", version=f"afford-sim {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )
    for name in COMMAND_MODULES:
        importlib.import_module(f"afford_sim.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code (0 success, 2 bad input)."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "anchor_with_pose", None) is not None:  # train --pose-anchor
        if args.pose is None:
            parser.error("--pose-anchor needs --pose")
        args.anchor = args.anchor_with_pose
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        code: int = args.func(args)
        return code
    except AffordSimError as err:
        print(f"afford-sim: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("afford-sim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `afford-sim catalogue | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
