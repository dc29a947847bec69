"""Subcommands of `bipedq`: one module each, see bipedq/cli.py.

Every subcommand's parser is made by `add_command` (a description, examples kept as written, and
each option's default shown by `HelpFormatter`); a command that takes a policy table takes it as
`add_table_argument` says, positionally or as --table. Nothing heavy is imported here: `bipedq
--help` builds every parser.
"""
from __future__ import annotations

import argparse
from pathlib import Path

TERRAINS = ("flat", "uphill", "downhill", "seesaw")


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Keeps the description's and the examples' line breaks (a line of prose is wrapped to the
    terminal, an indented line such as an example is left as written), and appends "(default: X)"
    to an option's help, except when there is nothing to show (None, False, an empty list) or the
    help already says what the default is (it mentions "default")."""

    def _fill_text(self, text, width, indent):
        import textwrap
        return "\n".join(line if not line or line[0].isspace() else
                         textwrap.fill(line, width, initial_indent=indent, subsequent_indent=indent)
                         for line in text.splitlines())

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (default is None or default is False or default == [] or default is argparse.SUPPRESS
                or "default" in text.lower()):
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return f"{text} (default: %(default)s)"
        return text


def add_command(sub, name: str, *, help: str, description: str, examples: list[str]):
    """The subparser of `bipedq NAME`: `help` is its line in `bipedq --help`, `description` (one or
    two sentences: what it does, what it writes) heads `bipedq NAME --help`, and `examples`
    (each a command line starting `bipedq NAME`, a `# comment` after it if wanted; the tests
    check they do) end it."""
    epilog = "examples:\n" + "\n".join(f"  {line}" for line in examples)
    return sub.add_parser(name, help=help, description=description, epilog=epilog,
                          formatter_class=HelpFormatter)


class _Positional(argparse.Action):
    """The positional TABLE: stores only when given, so an absent one leaves --table's value."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values is not None:
            setattr(namespace, self.dest, values)


PORT_HELP = "serial port or pyserial URL (/dev/ttyUSB0, socket://host:port)"
BAUD_DEFAULT = 57600     # the BT-210 Bluetooth module's


def add_link_arguments(p, baud: bool = True) -> None:
    """--port (required) and, unless baud=False, --baud: how a command reaches the robot."""
    p.add_argument("--port", required=True, help=PORT_HELP)
    if baud:
        p.add_argument("--baud", type=int, default=BAUD_DEFAULT, help="link baud rate (the BT-210's)")


def add_table_argument(p, *, help: str, dest: str = "table") -> None:
    """The policy table, given once: positionally (TABLE) or as --table TABLE. Either lands in
    args.<dest> (a Path); both, or neither, is a usage error (exit 2)."""
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(dest, nargs="?", type=Path, metavar="TABLE", action=_Positional, help=help)
    group.add_argument("--table", dest=dest, type=Path, metavar="TABLE",
                       help="the same, as an option (give TABLE one way, not both)")

