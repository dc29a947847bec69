"""The report's numbers and verdicts (bipedq.experiments.report.metrics) on small synthetic logs and walks:
no training, no simulator."""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from bipedq.experiments import report
from bipedq.experiments.report import markdown, metrics
from bipedq.experiments.report.runs import CAQ_EXPERIMENTS, SEESAW_RUNS, TABLE_RUNS, NominalWalk, RunData, TableRobustness
from bipedq.robustness import OneAtATime, Robustness, Walks

EPISODES = 40
SCHEDULE = dataclasses.replace(report.QUICK, flat_episodes=EPISODES, slope_episodes=EPISODES,
                               seesaw_episodes=EPISODES, seeds=2)


def _log(steps, distance=None, fallen=None, crossed=None) -> dict:
    steps = np.asarray(steps, dtype=float)
    n = len(steps)
    return {"steps": steps, "distance_m": np.asarray(distance if distance is not None else steps / 100, float),
            "fallen": np.asarray(fallen if fallen is not None else np.zeros(n), float),
            "crossed": np.asarray(crossed if crossed is not None else np.zeros(n), float)}


def _walk(steps=300, distance_m=3.0, fallen=False, crossed=False):
    return SimpleNamespace(steps=steps, distance_m=distance_m, fallen=fallen, crossed=crossed)


def _walks(name, full, count=10, max_steps=300, distance=1.0):
    """`full` of `count` robots walk max_steps; every robot walks `distance` m."""
    return Walks(name, max_steps, [max_steps] * full + [10] * (count - full), [distance] * count,
                 [False] * count)


def _data(caq_m=1.2, daq_m=1.0, ktl_crossed=(1, 1), single_crossed=(0, 0), robustness=None) -> RunData:
    """Two seeds; flat CAQ walks caq_m per episode at the end, DAQ daq_m; the seesaw runs cross
    in training from episode 11 where asked (log.csv's crossed), and their tables cross alike."""
    logs, greedy = {}, {}
    ramp = np.minimum(np.arange(1, EPISODES + 1) * 10, 300)
    for n, (_, terrain) in CAQ_EXPERIMENTS.items():
        limit = 300 if terrain == "flat" else 100
        per_m = {"flat_caq": caq_m, "flat_daq": daq_m}.get(n, 1.0)
        logs[n] = [_log(np.minimum(ramp, limit), np.full(EPISODES, per_m)) for _ in range(2)]
        greedy[n] = [_walk(limit) for _ in range(2)]
    for n in SEESAW_RUNS:
        crosses = ktl_crossed if n == "seesaw_ktl" else single_crossed
        logs[n] = [_log(np.full(EPISODES, 60), np.full(EPISODES, 0.5),
                        crossed=(np.arange(EPISODES) >= 10).astype(float) * c) for c in crosses]
        greedy[n] = [_walk(60, 0.7, crossed=bool(c)) for c in crosses]
    last = {n: [(300.0, 200.0)] * 2 for n in CAQ_EXPERIMENTS}
    return RunData(SCHEDULE, logs, {}, {}, greedy, last, [[], []], robustness or {})


def _table_robustness(table_full, base_full, table_m, base_m, terrain="flat"):
    max_steps = 300 if terrain == "flat" else 100
    held = Robustness(terrain, "bioloid", 0, 5, _walks("table", table_full, max_steps=max_steps, distance=table_m),
                      _walks("constant action 5", base_full, max_steps=max_steps, distance=base_m),
                      14, _walks("constant action 14", base_full + 3, max_steps=max_steps, distance=base_m * 2))
    sweep = [OneAtATime("torso.mass_kg", "low", 0.9, max_steps, 12), OneAtATime("torso.mass_kg", "high", 1.1, 40, max_steps),
             OneAtATime("servos.offset_counts", "low", (-3,) * 18, max_steps, max_steps),
             OneAtATime("servos.offset_counts", "high", (3,) * 18, 8, 9)]
    return TableRobustness(NominalWalk(max_steps, 3.0, False, False), NominalWalk(max_steps, 2.5, False, False),
                           held, sweep)


def _all_robustness(table_full=6, base_full=2, table_m=1.5, base_m=1.0):
    return {n: [_table_robustness(table_full, base_full, table_m, base_m, t) for _ in range(2)]
            for n, t in TABLE_RUNS.items()}


# ---- first episodes -------------------------------------------------------------------------------

def test_first_episode_reaching_is_one_based_and_none_when_never():
    assert metrics.first_episode_reaching(np.array([10, 300, 20, 300]), 300) == 2
    assert metrics.first_episode_reaching(np.array([10, 299]), 300) is None


def test_reliably_needs_nine_in_ten_not_one_lucky_episode():
    lucky = np.array([300] + [10] * 30)
    assert metrics.first_episode_reliably(lucky, 300, 10) is None
    learned = np.array([10] * 20 + [300] * 20)
    assert metrics.first_episode_reliably(learned, 300, 10) == 20     # one miss, then nine
    assert metrics.first_episode_reliably(learned, 300, 40) is None
    one_miss = np.array([10] * 5 + [300] * 4 + [10] + [300] * 5)
    assert metrics.first_episode_reliably(one_miss, 300, 10) == 6


# ---- the paper's targets --------------------------------------------------------------------------

def test_caq_target_met_at_twenty_percent_farther_and_not_below():
    met = dict((t, ok) for t, ok, _ in metrics.compute(_data(caq_m=1.25)).verdicts)
    missed = dict((t, ok) for t, ok, _ in metrics.compute(_data(caq_m=1.1)).verdicts)
    key = next(t for t in met if t.startswith("CAQ walks >= 20%"))
    assert met[key] is True and missed[key] is False
    assert metrics.compute(_data(caq_m=1.1)).gain == pytest.approx(0.1)


def test_a_seesaw_crossing_is_log_csvs_crossed_column_not_distance():
    data = _data()
    # far past the board's end but not crossed (fell there), and crossed at a short distance
    data.logs["seesaw_only_flat"][0]["distance_m"][:] = 5.0
    data.logs["seesaw_only_uphill"][0]["crossed"][3] = 1.0
    r = metrics.compute(data)
    assert r.full["seesaw_only_flat"][0] is None
    assert r.full["seesaw_only_uphill"][0] == 4
    assert r.full["seesaw_ktl"] == [11, 11]


def test_ktl_target_partly_when_a_single_experience_also_crosses_on_one_seed():
    verdict = lambda d: next(ok for t, ok, _ in metrics.compute(d).verdicts if t.startswith("KTL"))  # noqa: E731
    assert verdict(_data()) is True
    assert verdict(_data(single_crossed=(1, 0))) == "partly"
    assert verdict(_data(single_crossed=(1, 1))) is False
    assert verdict(_data(ktl_crossed=(0, 0))) is False


def test_no_robustness_results_without_held_out_walks():
    assert metrics.compute(_data()).robustness is None


# ---- robustness ---------------------------------------------------------------------------------

def test_beating_the_constant_gait_needs_as_many_robots_full_and_farther():
    beats = metrics.compare(_walks("t", 5, distance=2.0), _walks("b", 3, distance=1.0))
    assert beats.more_full and beats.farther and beats.beats
    nearer = metrics.compare(_walks("t", 5, distance=0.5), _walks("b", 3, distance=1.0))
    assert nearer.more_full and not nearer.farther and not nearer.beats
    as_many = metrics.compare(_walks("t", 3, distance=2.0), _walks("b", 3, distance=1.0))
    assert as_many.more_full and as_many.beats
    fewer = metrics.compare(_walks("t", 2, distance=2.0), _walks("b", 3, distance=1.0))
    assert not fewer.more_full and not fewer.beats


def test_compare_refuses_walks_on_different_robots():
    with pytest.raises(ValueError):
        metrics.compare(_walks("t", 1, count=10), _walks("b", 1, count=9))


def test_on_the_seesaw_only_a_crossing_is_full_not_100_phases_on_the_board():
    crossing = Walks("t", 100, [70, 70, 10], [1.0, 1.0, 0.1], [True, True, False], crossing=True)
    marking_time = Walks("b", 100, [100, 100, 100], [0.3] * 3, [False] * 3, crossing=True)
    c = metrics.compare(crossing, marking_time)
    assert (c.table_full, c.baseline_full) == (2, 0) and c.beats
    # off the seesaw the same walks are judged by their phases
    assert Walks("b", 100, [100, 100, 100], [0.3] * 3, [False] * 3).full == 3


def test_robustness_verdict_yes_partly_no_and_says_what_failed():
    win = metrics.Comparison(6, 2, 50, 1.5, 1.0)
    lose = metrics.Comparison(2, 6, 50, 0.5, 1.0)
    closer = metrics.Comparison(6, 2, 50, 0.9, 1.0)
    assert metrics.robustness_verdict("x", [win, win]).met is True
    partly = metrics.robustness_verdict("x", [win, closer])
    assert partly.met == "partly" and "1/2 seeds" in partly.text and "not farther" in partly.text
    assert "fewer robots full" not in partly.text
    no = metrics.robustness_verdict("x", [lose, lose])
    assert no.met is False and no.text.startswith("no:") and "fewer robots full" in no.text


def test_robustness_results_judge_every_table_run():
    r = metrics.compute(_data(robustness=_all_robustness())).robustness
    assert set(r.verdicts) == set(TABLE_RUNS)
    assert all(v.met is True for v in r.verdicts.values())
    # the family's constant gait (3 more robots full, twice as far) is the harder bar
    assert set(r.family_verdicts) == set(TABLE_RUNS)
    assert all(v.met is False for v in r.family_verdicts.values())
    assert r.count == 10 and r.family == "bioloid"
    worse = metrics.compute(_data(robustness=_all_robustness(table_full=1, base_full=4))).robustness
    assert all(v.met is False for v in worse.verdicts.values())


def test_sweep_rows_put_both_ends_and_every_seed_on_one_row():
    rows = metrics.sweep_rows([_table_robustness(1, 1, 1, 1).sweep, _table_robustness(1, 1, 1, 1).sweep])
    assert [r.path for r in rows] == ["torso.mass_kg", "servos.offset_counts"]
    torso = rows[0]
    assert (torso.low, torso.high) == (0.9, 1.1)
    assert torso.table_low == [300, 300] and torso.table_high == [40, 40]
    assert (torso.baseline_low, torso.baseline_high) == (12, 300)
    # ends walked in full: table per seed (torso low, offsets low), constant (torso high, offsets low)
    assert metrics.sweep_full(rows, 300, 2) == ([2, 2], 2)


def test_on_the_seesaw_the_sweep_counts_and_marks_crossings_not_phases():
    # a crossing ends the episode early (79 phases), a robot marking time walks all 100
    sweep = [OneAtATime("torso.mass_kg", "low", 0.9, 79, 100, table_crossed=True),
             OneAtATime("torso.mass_kg", "high", 1.1, 100, 60, baseline_crossed=True)]
    rows = metrics.sweep_rows([sweep])
    assert metrics.sweep_full(rows, 100, 1, crossing=True) == ([1], 1)
    assert metrics.sweep_full(rows, 100, 1) == ([1], 1)        # by phases: the other two walks
    seesaw = _table_robustness(6, 2, 1.5, 1.0, "seesaw")
    seesaw.sweep[:] = sweep
    data = _all_robustness()
    data["seesaw_ktl"] = [seesaw, seesaw]
    text = "\n".join(markdown.robustness_lines(metrics.compute(_data(robustness=data)).robustness))
    assert "| torso.mass_kg | 0.9 | 79c, 79c | 100 | 1.1 | 100, 100 | 60c |" in text
    assert "Crossed at 1, 1 of 2 ends (table, per seed), 1 (constant gait)." in text


def test_the_markdown_section_puts_the_baseline_beside_the_table():
    r = metrics.compute(_data(robustness=_all_robustness()))
    text = "\n".join(markdown.robustness_lines(r.robustness))
    assert text.startswith(f"## {report.ROBUSTNESS_TITLE}")
    header = next(line for line in text.splitlines() if line.startswith("| run | seed"))
    assert "held-out full: table | held-out full: constant" in header
    assert "| flat_caq | 0 | 5 | 300 phases, 3.00 m | 300 phases, 2.50 m | 6/10 (60%) | 2/10 (20%) | 1.50 m | 1.00 m |" in text
    assert "- **seesaw_ktl**: yes" in text
    assert "| servos.offset_counts | -3 (each) | 300, 300 | 300 | 3 (each) | 8, 8 | 9 |" in text


@pytest.mark.parametrize("terrain, table_full", [("seesaw", 1), ("flat", 2)])
def test_a_kept_robustness_file_is_judged_by_its_terrain_task(tmp_path, terrain, table_full):
    # robustness-FAMILY.json keeps each robot's phases and crossing; reading it back, a seesaw
    # walk is full only if it crossed, any other terrain's when it walked every phase
    import json
    from bipedq.experiments.report.runs import load_robustness
    walk = {"steps": 100, "distance_m": 0.5, "fallen": False, "crossed": False}
    walks = {"name": "t", "max_steps": 100, "steps": [100, 80, 100], "distance_m": [0.5, 0.7, 0.4],
             "crossed": [False, True, False] if terrain == "seesaw" else [False] * 3}
    path = tmp_path / "robustness-bioloid.json"
    path.write_text(json.dumps({"key": {"terrain": terrain, "family": "bioloid", "seed": 0},
                                "constant_action": 12, "family_action": 14,
                                "nominal": {"table": walk, "baseline": walk},
                                "held_out": {"table": walks, "baseline": walks, "family_baseline": walks},
                                "one_at_a_time": []}))
    held = load_robustness(path).held
    assert held.table.full == held.baseline.full == held.family_baseline.full == table_full


def test_each_terrains_constant_gaits_are_one_job_that_its_tables_judgements_wait_for(tmp_path):
    # The constant gaits do not depend on the table: the report walks them once per terrain
    # (runs/baselines-FAMILY/TERRAIN.json) and every held-out judgement reads that file.
    from bipedq.experiments.report.runs import jobs_of
    jobs = {j.key: j for j in jobs_of(SCHEDULE, tmp_path)}
    baselines = {k for k in jobs if k.startswith("baselines:")}
    assert baselines == {f"baselines:{t}" for t in set(TABLE_RUNS.values())}
    judged = [j for k, j in jobs.items() if k.startswith("robustness:")]
    assert len(judged) == len(TABLE_RUNS) * SCHEDULE.seeds
    for j in judged:
        run = j.key.split(":", 1)[1]
        terrain = TABLE_RUNS[run.split("/")[0]]
        assert set(j.deps) == {run, f"baselines:{terrain}"}
        assert j.reads == (f"baselines-bioloid/{terrain}.json",)
        assert jobs[f"baselines:{terrain}"].arg[0] == j.reads[0]
