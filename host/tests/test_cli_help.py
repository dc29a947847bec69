"""`bipedq CMD --help` as a user meets it (issue 34): every subcommand has a description, examples
that start `bipedq CMD`, help for each option with its default shown once; the table is TABLE or
--table TABLE, given once; one name for one thing across subcommands."""
from __future__ import annotations

import argparse
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bipedq import commands
from bipedq.cli import build_parser

# found as bipedq/cli.py finds them: every module of bipedq/commands/
COMMANDS = sorted(m.name for m in pkgutil.iter_modules(commands.__path__))
TABLE_COMMANDS = ("evaluate", "hil", "upload", "verify")


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    [action] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def bipedq(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bipedq.cli", *argv], capture_output=True, text=True,
                          timeout=60)


def words(text: str) -> str:
    return " ".join(text.split())


def test_every_command_module_is_a_subcommand():
    assert len(COMMANDS) >= 13
    assert sorted(subparsers()) == COMMANDS


@pytest.mark.parametrize("name", COMMANDS)
def test_help_has_a_description_examples_and_exits_0(name):
    p = subparsers()[name]
    assert p.description and len(p.description.split()) >= 5, f"bipedq {name}: no description"
    done = bipedq(name, "--help")
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert words(p.description)[:60] in words(out)
    assert "examples:" in out, f"bipedq {name} --help shows no examples"
    examples = [line.strip() for line in out.split("examples:", 1)[1].splitlines() if line.strip()]
    assert examples and all(e.startswith(f"bipedq {name}") for e in examples), examples
    assert re.search(rf"^  bipedq {name}\b", out, re.M)
    assert "(default: None)" not in out and "(default: False)" not in out and "(default: [])" not in out


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_has_help_and_shows_its_default_once(name):
    p = subparsers()[name]
    formatter = p._get_formatter()
    for action in p._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        label = "/".join(action.option_strings) or action.metavar or action.dest
        assert action.help and action.help.strip() and action.help != argparse.SUPPRESS, \
            f"bipedq {name} {label}: no help text"
        shown = formatter._get_help_string(action) % {"default": action.default}
        assert shown.lower().count("default") <= 1, f"bipedq {name} {label}: the default twice: {shown!r}"
        if action.default not in (None, False, [], argparse.SUPPRESS) and action.option_strings:
            assert "default" in shown.lower(), f"bipedq {name} {label}: its default is not shown"


def test_the_formatter_shows_a_default_only_where_there_is_one():
    p = argparse.ArgumentParser(formatter_class=commands.HelpFormatter)
    p.add_argument("--a", type=int, default=7, help="shown")
    p.add_argument("--b", help="nothing to show")
    p.add_argument("--c", action="store_true", help="a flag")
    p.add_argument("--d", type=int, default=3, help="said here (default 3, the firmware's)")
    p.add_argument("--e", action="append", default=[], help="repeatable")
    text = words(p.format_help())
    assert "shown (default: 7)" in text
    assert "nothing to show --c" in text and "a flag --d" in text
    assert "(default 3, the firmware's) --e" in text and text.count("default") == 2


@pytest.mark.parametrize("name", TABLE_COMMANDS)
def test_the_table_is_positional_or_an_option_to_the_same_value(name):
    p = build_parser()
    port = ["--port", "loop://"] if name in ("upload", "verify") else []
    dest = "run_dir" if name == "evaluate" else "table"
    positional = p.parse_args([name, *port, "runs/flat"])
    option = p.parse_args([name, *port, "--table", "runs/flat"])
    assert getattr(positional, dest) == getattr(option, dest) == Path("runs/flat")
    assert p.parse_args([name, "--table", "runs/x", *port]).__dict__ == \
        p.parse_args([name, *port, "runs/x"]).__dict__


@pytest.mark.parametrize("name", TABLE_COMMANDS)
@pytest.mark.parametrize("table", [["--table", "X", "Y"], ["Y", "--table", "X"], []],
                         ids=["option-then-positional", "positional-then-option", "neither"])
def test_the_table_given_twice_or_not_at_all_is_a_usage_error(name, table, capsys):
    port = ["--port", "loop://"] if name in ("upload", "verify") else []
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([name, *port, *table])
    assert e.value.code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith(f"bipedq {name}: error: "), errors
    assert "TABLE" in errors[0] and "--table" in errors[0]


def test_upload_with_both_table_forms_exits_2_with_one_message():
    done = bipedq("upload", "--port", "loop://", "--table", "X", "Y")
    assert done.returncode == 2 and done.stdout == ""
    errors = [line for line in done.stderr.splitlines() if not line.startswith(("usage:", " "))]
    assert len(errors) == 1, done.stderr
    assert errors[0].startswith("bipedq upload: error: argument TABLE: not allowed with argument --table")


def test_hil_keeps_its_table_option_contract():   # issue 32: bipedq hil --firmware qemu --robot sim3d --table DIR
    args = build_parser().parse_args(["hil", "--firmware", "qemu", "--robot", "sim3d", "--table", "runs/flat"])
    assert (args.firmware, args.robot, args.table) == ("qemu", "sim3d", Path("runs/flat"))


def test_transfer_robots_is_a_family_and_count_a_number():
    p = build_parser()
    args = p.parse_args(["transfer"])
    assert (args.robots, args.count) == ("bioloid", 50)       # what transfer used before the rename
    args = p.parse_args(["transfer", "--robots", "configs/robots/bioloid.toml", "--count", "20"])
    assert (args.robots, args.count) == ("configs/robots/bioloid.toml", 20)
    with pytest.raises(SystemExit):
        p.parse_args(["transfer", "--count", "many"])


@pytest.mark.parametrize("argv", [["train", "--out", "x"], ["evaluate", "runs/x"], ["hil", "runs/x"]])
def test_terrain_has_the_same_choices_everywhere(argv, capsys):
    p = build_parser()
    assert p.parse_args([*argv, "--terrain", "seesaw"]).terrain == "seesaw"
    if argv[0] != "hil":   # train and evaluate: not given is None (the --config's or the run's)
        assert p.parse_args(argv).terrain is None
    with pytest.raises(SystemExit) as e:
        p.parse_args([*argv, "--terrain", "hills"])
    assert e.value.code == 2 and "flat, uphill, downhill, seesaw" in words(capsys.readouterr().err).replace("'", "")


def test_help_imports_nothing_heavy():
    heavy = ("numpy", "serial", "rich", "tqdm", "matplotlib", "mujoco", "pymunk", "scipy", "ray",
             "sim2d", "sim3d", "bipedq_core")
    code = ("import sys; from bipedq.cli import build_parser; build_parser(); "
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
