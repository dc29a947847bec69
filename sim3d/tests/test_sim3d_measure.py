"""python -m sim3d.measure: its arguments (the walks themselves are bipedq bench sim's)."""
import pytest

from sim3d import measure


@pytest.mark.parametrize("argv", [["--help"], ["constant", "--help"], ["speed", "--help"]])
def test_help_prints_usage_and_runs_nothing(argv, capsys, monkeypatch):
    monkeypatch.setattr(measure, "constant", lambda *a: pytest.fail("walked on --help"))
    monkeypatch.setattr(measure, "speed", lambda *a: pytest.fail("measured on --help"))
    with pytest.raises(SystemExit) as e:
        measure.main(argv)
    assert e.value.code == 0
    assert "usage:" in capsys.readouterr().out


@pytest.mark.parametrize("argv, names", [(["constant", "moon"], "moon"), (["speed", "flat", "ice"], "ice"),
                                         (["constant", "flat", "0"], "phases must be at least 1")])
def test_a_bad_terrain_or_phase_count_is_named(argv, names, capsys):
    with pytest.raises(SystemExit) as e:
        measure.main(argv)
    assert e.value.code == 2
    assert names in capsys.readouterr().err


def test_the_arguments_reach_the_measurement(monkeypatch):
    calls = []
    monkeypatch.setattr(measure, "constant", lambda *a: calls.append(("constant", *a)))
    monkeypatch.setattr(measure, "speed", lambda *a: calls.append(("speed", *a)))
    measure.main(["constant", "uphill", "100"])
    measure.main(["speed", "flat", "seesaw"])
    measure.main([])
    assert calls == [("constant", "uphill", 100), ("speed", ("flat", "seesaw")), ("speed", ("flat",))]
