"""Fixtures of the hardware-in-the-loop tests: which firmware builds exist, a trained table."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil_support import require_firmware


@pytest.fixture(params=["native", "qemu"])
def firmware(request) -> str:
    require_firmware(request.param)
    return request.param


@pytest.fixture(scope="session")
def trained_table(tmp_path_factory):
    """A CAQ table from a short training run on flat ground: good enough to walk a while.
    BIPEDQ_HIL_TABLE=path reuses a table instead (quicker when iterating on the HIL tests)."""
    if os.environ.get("BIPEDQ_HIL_TABLE"):
        return Path(os.environ["BIPEDQ_HIL_TABLE"])
    out = tmp_path_factory.mktemp("caq-flat")
    cmd = [sys.executable, "-m", "bipedq.cli", "train", "--algo", "caq", "--terrain", "flat",
           "--episodes", "300", "--seed", "0", "--out", str(out), "--quiet"]
    subprocess.run(cmd, check=True, timeout=300)
    return out / "table.bin"


@pytest.fixture(scope="session")
def seesaw_ktl_table(tmp_path_factory):
    """A KTL table from `bipedq train --algo ktl` over three constant-gait experiences (NE_short,
    SW_short, SE_long): none crosses the seesaw alone, the switch seed 1 learns does (82 phases,
    0.70 m; as test_learners_sim's KTL test)."""
    from bipedq.learners.ktl import Experience
    from bipedq.training import export_table
    root = tmp_path_factory.mktemp("seesaw-ktl")
    cmd = [sys.executable, "-m", "bipedq.cli", "train", "--algo", "ktl", "--terrain", "seesaw",
           "--episodes", "100", "--seed", "1", "--out", str(root / "ktl"), "--quiet"]
    for action in (2, 10, 15):
        (root / f"a{action}").mkdir()
        export_table(root / f"a{action}" / "table.bin", Experience.constant(action), generation=1)
        cmd += ["--experience", str(root / f"a{action}")]
    subprocess.run(cmd, check=True, timeout=300)
    return root / "ktl" / "table.bin"
