"""The user's commands against the real firmware: upload (progress, verify, commit, generation),
verify, status, a refused stale upload, and `bipedq hil` end to end."""
from __future__ import annotations

import pytest

from hil_support import random_table_bytes, require_firmware

from bipedq.cli import main
from bipedq.hil import HilRig


@pytest.fixture
def native_rig():
    require_firmware("native")
    with HilRig("native") as rig:
        yield rig


def test_upload_verify_status_against_the_native_firmware(native_rig, tmp_path, capsys):
    table = tmp_path / "table.bin"
    table.write_bytes(random_table_bytes(7))
    port = native_rig.host_url
    assert main(["upload", "--port", port, str(table)]) == 0
    out = capsys.readouterr().out
    assert "generation 7 is active" in out and "verified by read-back" in out
    assert main(["verify", "--port", port, str(table)]) == 0
    assert "equals" in capsys.readouterr().out
    assert main(["status", "--port", port]) == 0
    out = capsys.readouterr().out
    assert "on native" in out and "generation 7" in out

    other = tmp_path / "other.bin"
    other.write_bytes(random_table_bytes(8))
    assert main(["verify", "--port", port, str(other)]) == 2
    assert "differs" in capsys.readouterr().err

    stale = tmp_path / "stale.bin"
    stale.write_bytes(random_table_bytes(7, seed=99))
    assert main(["upload", "--port", port, str(stale)]) == 2
    assert "not newer" in capsys.readouterr().err


def test_upload_refuses_a_corrupt_table_file_before_talking(native_rig, tmp_path, capsys):
    table = tmp_path / "table.bin"
    data = bytearray(random_table_bytes(3))
    data[1000] ^= 0xFF
    table.write_bytes(bytes(data))
    assert main(["upload", "--port", native_rig.host_url, str(table)]) == 2
    assert "crc" in capsys.readouterr().err.lower()


def test_hil_command_reports_firmware_beside_python(trained_table, capsys):
    require_firmware("native")
    assert main(["hil", "--firmware", "native", "--table", str(trained_table), "--terrain", "flat",
                 "--steps", "20"]) == 0
    out = capsys.readouterr().out
    assert "actions agree on" in out and "firmware cycle time" in out and "Python evaluate" in out


def test_upload_to_nothing_is_one_clear_line(tmp_path, capsys):
    table = tmp_path / "table.bin"
    table.write_bytes(random_table_bytes(2))
    assert main(["upload", "--port", str(tmp_path / "no-such-tty"), str(table)]) == 2
    assert "cannot open" in capsys.readouterr().err


def test_monitor_records_the_firmwares_walk(native_rig, tmp_path, capsys):
    import csv

    from bipedq_core import messages as M

    with native_rig.link() as link:
        link.upload_table(random_table_bytes(4))
        link.set_mode(M.Mode.WALK)
    record = tmp_path / "walk.csv"
    assert main(["monitor", "--port", native_rig.host_url, "--frames", "60", "--record", str(record),
                 "--quiet"]) == 0
    rows = list(csv.DictReader(record.open()))
    assert len(rows) == 60
    cycles = [int(r["cycle"]) for r in rows]
    assert cycles == list(range(cycles[0], cycles[0] + 60)), "one frame per control cycle, none lost"
    assert {r["mode"] for r in rows} <= {"walk", "safe"}
    assert "60 frames (0 missed)" in capsys.readouterr().out
