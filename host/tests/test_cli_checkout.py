"""The checkout is the package's, not the user's folder (issue 34, "Writing into the checkout"):
`bipedq report` and `bipedq transfer` write their default outputs in the current folder and
never into the checkout's docs/, and a data file is found by one rule everywhere: a bare name
(no '/', no .toml) is the package's own (configs/NAME.toml, configs/robots/NAME.toml,
configs/sweeps/NAME.toml), anything else a path from the current folder (bipedq.datafiles)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from folder_digest import tree_digest

from bipedq import datafiles, runlock
from bipedq.cli import build_parser, main
from bipedq.errors import UserError
from bipedq.paths import ROOT

DOCS = ROOT / "docs"
# What the old defaults wrote, in the checkout or its root (the current folder's names).
OUTPUTS = ("replication.md", "figures", "sim3d.md", "runs/report-quick")


def bipedq(*argv, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """The bipedq a user types, from `cwd`."""
    script = Path(sys.executable).with_name("bipedq")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "bipedq.cli"]
    return subprocess.run(cmd + [str(a) for a in argv], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


class Checkout:
    """The checkout's docs/ and root before a command, to compare after it."""

    def __init__(self):
        self.docs = tree_digest(DOCS)
        self.absent = [n for n in OUTPUTS if not (ROOT / n).exists()]

    def assert_unchanged(self):
        after = tree_digest(DOCS)
        changed = sorted(k for k in set(self.docs) | set(after) if self.docs.get(k) != after.get(k))
        assert not changed, f"the command wrote into the checkout's docs/: {changed}"
        made = [n for n in self.absent if (ROOT / n).exists()]
        assert not made, f"the command wrote into the checkout's root: {made}"


# ---- report --------------------------------------------------------------------------------------

def test_report_quick_from_another_folder_writes_there_and_leaves_the_checkout_alone(tmp_path):
    # The whole command with its defaults: 24 s from nothing here (2 cores), so no smaller
    # configuration is needed.
    before = Checkout()
    r = bipedq("report", "--quick", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before.assert_unchanged()
    doc = tmp_path / "replication.md"
    assert doc.is_file() and "wrote replication.md" in r.stdout
    text = doc.read_text()
    assert "Written by `bipedq report --quick` (quick schedule" in text
    assert "](figures/fig14_flat_steps.png)" in text
    for fig in ("fig14_flat_steps.png", "fig18_seesaw_ktl.png", "fig19_seesaw_experiences.png"):
        assert (tmp_path / "figures" / fig).is_file()
    runs = tmp_path / "runs" / "report-quick"
    assert (runs / "flat_caq" / "seed0" / "table.bin").is_file()
    assert (runs / "seesaw_ktl" / "seed1" / "table.bin").is_file()
    # and --no-train draws the same report from those runs, the doc named explicitly
    r = bipedq("report", "--quick", "--no-train", "--doc", "again/report.md", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "again" / "figures" / "fig14_flat_steps.png").is_file()
    assert "Written by `bipedq report --quick --doc again/report.md`" in (tmp_path / "again" / "report.md").read_text()
    before.assert_unchanged()


def test_report_no_train_without_runs_is_one_clear_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report", "--quick", "--no-train"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "runs/report-quick holds no runs of the quick schedule" in err[0]
    assert "run without --no-train first" in err[0] and "FileNotFoundError" not in err[0]
    assert not (tmp_path / "runs").exists() and not (tmp_path / "replication.md").exists()


def test_report_no_train_with_some_runs_missing_names_them(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r" / "flat_caq" / "seed0").mkdir(parents=True)
    (tmp_path / "r" / "flat_caq" / "seed0" / "table.bin").write_bytes(b"")
    assert main(["report", "--quick", "--seeds", "1", "--no-train", "--runs", "r"]) == 2
    err = capsys.readouterr().err
    assert "r lacks 7 of the 8 runs of the quick schedule (flat_daq/seed0," in err
    assert "trains only the missing ones" in err


def test_report_refuses_a_runs_folder_in_use_and_a_runs_that_is_a_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with runlock.hold(tmp_path / "busy", "bipedq report --quick --runs busy"):
        assert main(["report", "--quick", "--runs", "busy"]) == 2
        assert sorted(p.name for p in (tmp_path / "busy").iterdir()) == [runlock.LOCK_NAME]
    err = capsys.readouterr().err
    assert "busy is in use by pid" in err and "bipedq report --quick --runs busy" in err
    (tmp_path / "afile").write_text("x")
    assert main(["report", "--quick", "--runs", "afile"]) == 2
    assert "--runs afile is a file, not a folder" in capsys.readouterr().err
    (tmp_path / "adir").mkdir()
    assert main(["report", "--quick", "--doc", "adir"]) == 2
    assert "--doc adir is a folder" in capsys.readouterr().err
    assert (tmp_path / "afile").read_text() == "x" and not (tmp_path / "runs").exists()


# ---- transfer ------------------------------------------------------------------------------------

def _transfer_small() -> list[str]:
    """transfer's options that make it small: one table, the Python evaluation only, no training
    on sim3d, no robustness figures (the held-out count is --count N, or --robots N before the
    family became --robots)."""
    [sub] = [a for a in build_parser()._actions if hasattr(a, "choices") and isinstance(a.choices, dict)]
    options = {o for a in sub.choices["transfer"]._actions for o in a.option_strings}
    count = ["--count", "0"] if "--count" in options else ["--robots", "0"]
    return ["--tables", "flat_daq", "--firmware", "none", "--train-episodes", "0", *count]


def test_transfer_from_an_empty_folder_writes_there_and_leaves_the_checkout_alone(tmp_path):
    pytest.importorskip("mujoco")
    before = Checkout()
    # the table, trained small beforehand where transfer's default --runs looks (runs/NAME)
    r = bipedq("train", "--config", "flat_daq", "--episodes", "10", "--generation", "1",
               "--out", "runs/flat_daq", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = bipedq("transfer", *_transfer_small(), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before.assert_unchanged()
    doc = tmp_path / "sim3d.md"
    text = doc.read_text()
    from bipedq.commands.transfer import BEGIN, END
    assert text.startswith(BEGIN) and text.rstrip().endswith(END), "a new doc: the generated part alone"
    assert "_Written by `bipedq transfer` (" in text and "sim2d tables from `runs/`" in text
    assert (tmp_path / "figures" / "sim3d_constants.png").is_file()
    assert (tmp_path / "figures" / "sim3d_zmp_traces.png").is_file()
    # again, into a document of one's own with text around the markers: that text is kept
    mine = tmp_path / "notes" / "mine.md"
    mine.parent.mkdir()
    mine.write_text(f"# Mine\n\nbefore\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    r = bipedq("transfer", *_transfer_small(), "--doc", "notes/mine.md", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = mine.read_text()
    assert text.startswith("# Mine\n\nbefore\n\n") and text.endswith("\n\nafter\n") and "\nold\n" not in text
    assert "_Written by `bipedq transfer --doc notes/mine.md` (" in text
    assert (tmp_path / "notes" / "figures" / "sim3d_constants.png").is_file()
    before.assert_unchanged()


# ---- names and paths -----------------------------------------------------------------------------

def _train(out: str, *config) -> None:
    assert main(["train", *config, "--episodes", "6", "--eval-every", "3", "--generation", "1",
                 "--out", out]) == 0


def test_a_config_name_and_a_path_from_another_folder_train_the_same_run(tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b" / "deeper"
    a.mkdir()
    b.mkdir(parents=True)
    (a / "flat_caq").write_text("not a config: a bare name is the package's, not this file")
    monkeypatch.chdir(a)
    _train("run", "--config", "flat_caq")
    monkeypatch.chdir(b)
    _train("run", "--config", os.path.relpath(ROOT / "configs" / "flat_caq.toml", b))
    for name in ("log.csv", "eval.csv", "table.bin"):
        assert (a / "run" / name).read_bytes() == (b / "run" / name).read_bytes(), name


def test_a_path_is_from_the_current_folder_and_a_name_from_the_package(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert datafiles.config_file("flat_caq") == ROOT / "configs" / "flat_caq.toml"
    assert datafiles.sweep_file("example") == ROOT / "configs" / "sweeps" / "example.toml"
    assert datafiles.family_file("bioloid") == ROOT / "configs" / "robots" / "bioloid.toml"
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "flat_caq.toml").write_text('algo = "caq"\n')
    assert datafiles.config_file("configs/flat_caq.toml") == Path("configs/flat_caq.toml")
    (tmp_path / "mine.toml").write_text("")
    assert datafiles.config_file("mine.toml") == Path("mine.toml")
    from sim2d.family import FAMILY_DIR, family_path
    (tmp_path / "bioloid").mkdir()            # a folder named like the family: the name still wins
    assert family_path("bioloid") == FAMILY_DIR / "bioloid.toml"
    assert family_path("./bioloid.toml") == Path("./bioloid.toml")


@pytest.mark.parametrize("argv, name, known", [
    (["train", "--config", "no_such_experiment", "--out", "x"], "no_such_experiment",
     ["flat_caq", "seesaw_ktl", "uphill_caq_family"]),
    (["train", "--algo", "caq", "--terrain", "flat", "--episodes", "1", "--robots", "no_such_family",
      "--out", "x"], "no_such_family", ["bioloid"]),
    (["sweep", "no_such_sweep", "--out", "x", "--list"], "no_such_sweep", ["example", "replication"]),
])
def test_an_unknown_name_lists_the_known_ones(tmp_path, monkeypatch, capsys, argv, name, known):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for word in [name, *known]:
        assert word in err[0], err[0]
    assert not (tmp_path / "x").exists()


def test_a_missing_path_says_it_is_read_from_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError) as e:
        datafiles.config_file("configs/flat_caq.toml")     # the checkout's path, typed elsewhere
    assert "no such file" in str(e.value) and str(tmp_path) in str(e.value)
    assert "--config flat_caq" in str(e.value)
    with pytest.raises(UserError, match="no such file"):
        datafiles.sweep_file("configs/sweeps/example.toml")


def test_a_sweep_by_name_runs_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "example").write_text("not a sweep")
    assert main(["sweep", "example", "--out", "s", "--list"]) == 0
    assert "flat_caq-seed0: 150 episodes, to run" in capsys.readouterr().out


def test_a_ktl_configs_experiences_are_run_folders_from_the_current_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--config", "seesaw_ktl", "--episodes", "2", "--out", "runs/ktl"]) == 2
    err = capsys.readouterr().err
    assert "experience runs/flat_caq: no such folder" in err and str(tmp_path) in err
    assert "must be the folder of a trained CAQ run" in err
    for terrain in ("flat", "uphill", "downhill"):
        _train(f"runs/{terrain}_caq", "--config", f"{terrain}_caq")
    assert main(["train", "--config", "seesaw_ktl", "--episodes", "2", "--out", "runs/ktl"]) == 0
    assert (tmp_path / "runs" / "ktl" / "table.bin").is_file()
