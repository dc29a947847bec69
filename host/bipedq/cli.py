"""The `bipedq` command: train, evaluate, upload, monitor, flash, hil, report, bench.

Each subcommand lives in its own module under bipedq/commands/, exposing
`register(subparsers)` (adds its parser, with `set_defaults(func=run)`) and `run(args) -> int`.
Modules import heavy packages inside `run`, so `bipedq --help` stays fast.

What reaches the user is one line per problem and exit status 2, never a traceback: a UserError
says what is wrong with an input, and any OSError (a folder that cannot be written, a file that
is a directory) names the operation, the path and the cause. `--debug` keeps the traceback.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from bipedq import __version__
from bipedq import commands
from bipedq.errors import UserError, describe_os_error


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose usage errors are one line as every other error is."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="bipedq",
        description="Teach a Bioloid-class biped to walk: Q-learning over the ZMP (DAQ, CAQ, KTL), "
        "firmware tables over a framed serial link, and a simulator to train against.",
    )
    parser.add_argument("--version", action="version", version=f"bipedq {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error (for developers)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"bipedq.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:       # --help, --version, a usage error: their status, as a return
        return int(e.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"bipedq {args.command}: interrupted", file=sys.stderr)
        return 130
    except (UserError, OSError, UnicodeDecodeError) as e:
        if args.debug:
            raise
        message = describe_os_error(e) if isinstance(e, (OSError, UnicodeDecodeError)) else str(e)
        print(f"bipedq {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
