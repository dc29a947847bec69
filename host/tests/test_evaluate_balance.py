"""Balance that an open-loop gait cannot do (issue 32, the evaluation side): `bipedq evaluate
--robots` judges a table per simulator, pushed or not, beside its state-blind ablation (the same
table, each phase's ZMP state frozen at its modal state) and three open-loop rivals walked on the
same robots with the same pushes (bipedq.robustness.balance); --trace-push draws one pushed walk."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from bipedq import envs
from bipedq import robustness as R
from bipedq.evaluate import (EvalResult, constant_policy, modal_states, state_blind, table_policy, trace_walk,
                             walk)
from bipedq.learners import common
from bipedq.tablefile import PolicyTable, decode_table, encode_table

BIPEDQ = [sys.executable, "-m", "bipedq.cli"]


def make_table(choose):
    """A single-experience table whose greedy action in (phase, state) is choose(phase, state),
    zero bias, as the firmware would read it back."""
    q = np.zeros((1, common.PHASES, common.STATES, common.ACTIONS))
    for p in range(common.PHASES):
        for s in range(common.STATES):
            q[0, p, s, choose(p + 1, s)] = 1.0
    zeros = np.zeros((1, common.PHASES, common.ACTIONS, common.ELEMENTS))
    return decode_table(encode_table(PolicyTable(q, zeros, zeros, None, 1)))


def toe_or_heel(phase: int, state: int) -> int:
    """SE_short (14), but S_short (12) where the ZMP is in the front half of the sole."""
    return 12 if state // 9 >= 5 else 14


def test_modal_states_are_each_phases_most_visited_state():
    walks = [EvalResult(keys=[(1, 40, 1), (2, 41, 1), (3, 7, 1), (2, 41, 1), (3, 8, 1)]),
             EvalResult(keys=[(1, 40, 1), (2, 5, 1), (3, 8, 1), (3, 7, 1)])]
    # phase 3: 7 and 8 twice each -> the lower; phases 4-7 never walked -> the most visited overall
    assert modal_states(walks) == (40, 41, 7, 7, 7, 7, 7)
    assert modal_states([]) == (40,) * 7       # nothing walked: the centre of the sole


def test_the_ablation_freezes_the_state_a_state_dependent_table_walks_otherwise():
    env = envs.make_env("flat")
    table = make_table(toe_or_heel)
    walked = walk(table_policy(table), env, "flat", 0, 120)
    modal = modal_states([walked])
    blind = walk(state_blind(table, modal), env, "flat", 0, 120)
    # the table reads the state: within one phase it takes both actions
    by_phase = {p: {a for (ph, _, _), a in zip(walked.keys, walked.actions) if ph == p} for p in range(1, 8)}
    assert any(len(acts) > 1 for acts in by_phase.values())
    # the ablation sees the states go by, and takes the modal state's action whatever they are
    assert len({s for _, s, _ in blind.keys}) > 7
    for (phase, _, _), a in zip(blind.keys, blind.actions):
        assert a == toe_or_heel(phase, modal[phase - 1])
    assert blind.actions != walked.actions
    # the ablation is an open-loop gait: the per-phase gait of its modal states' actions
    gait = [toe_or_heel(p, modal[p - 1]) for p in range(1, 8)]
    from bipedq.evaluate import phase_gait_policy
    again = walk(phase_gait_policy(gait), env, "flat", 0, 120)
    assert (again.steps, again.distance_m, again.actions) == (blind.steps, blind.distance_m, blind.actions)


def test_a_constant_table_equals_its_ablation():
    env = envs.make_env("flat")
    table = make_table(lambda phase, state: 14)
    walked = walk(table_policy(table), env, "flat", 0, 80)
    blind = walk(state_blind(table, modal_states([walked])), env, "flat", 0, 80)
    constant = walk(constant_policy(14), env, "flat", 0, 80)
    for w in (blind, constant):
        assert (w.steps, w.distance_m, w.fallen, w.actions, w.keys) == \
            (walked.steps, walked.distance_m, walked.fallen, walked.actions, walked.keys)


def test_the_table_and_every_rival_walk_the_same_robots_with_the_same_pushes():
    from sim2d.disturbances import load_disturbances
    count, steps = 4, 120
    table = make_table(toe_or_heel)
    b = R.balance(table, "flat", "bioloid", count, max_steps=steps, disturbances="pushes", search_robots=2,
                  prior=((1, 13, 0, 14, 14, 14, 14), None))
    drawn = [tuple(e.pushes) for e in load_disturbances("pushes").held_out(count, 0, "sim2d")]
    assert all(drawn) and any(p[0].step < steps for p in drawn)      # some pushes land within the walks
    assert [r.role for r in b.rivals] == ["best constant", "prior", "best per-phase"]
    for w in [b.table, b.ablation] + [r.walks for r in b.rivals]:
        assert w.pushes == drawn and w.count == count
    assert b.unpushed is not None and b.unpushed.pushes == [()] * count
    # a rival walked phase by phase (env.step) on robot k with draw k: info's pushes are draw k's,
    # and it walks what balance() counted
    env = envs.make_env("flat")
    robots = envs.load_robot_family("bioloid").held_out(count)
    rival = b.rivals[0]
    action = int(rival.walks.name.split()[-1])
    episodes = load_disturbances("pushes").held_out(count, 0, "sim2d")
    for k in range(count):
        t = trace_walk(constant_policy(action), env, "flat", 0, steps, robots[k], episodes[k])
        applied = [r.push for r in t.phases if r.push]
        expected = [p for p in episodes[k].pushes if p.step < t.result.steps]
        assert [(d["step"], d["impulse_Ns"], d["direction_deg"]) for d in applied] == \
            [(p.step, p.impulse_Ns, p.direction_deg) for p in expected]
        assert (t.result.steps, t.result.distance_m) == (rival.walks.steps[k], rival.walks.distance_m[k])


def test_walks_shared_over_processes_are_the_walks_of_one():
    from sim2d.disturbances import load_disturbances
    robots = envs.load_robot_family("bioloid").held_out(5)
    episodes = load_disturbances("pushes").held_out(5, 0, "sim2d")
    policies = [constant_policy(14), table_policy(make_table(toe_or_heel))]
    one = R.walk_all(policies, "flat", "sim2d", 90, robots, episodes, jobs=1)
    two = R.walk_all(policies, "flat", "sim2d", 90, robots, episodes, jobs=2)
    fields = lambda r: (r.steps, r.distance_m, r.fallen, r.actions, r.keys, r.pushes)  # noqa: E731
    assert [[fields(r) for r in p] for p in one] == [[fields(r) for r in p] for p in two]


def test_the_per_phase_search_is_cached_in_the_process_and_kept_across_runs(tmp_path):
    family = envs.load_robot_family("bioloid")
    R._best_phase_gait.cache_clear()
    first = R.best_phase_gait("flat", family, 20, "sim2d", 2, keep=tmp_path)
    assert first is R.best_phase_gait("flat", "bioloid", 20, "sim2d", 2, keep=tmp_path)   # the same call
    assert not first.kept and 0 < first.walks <= 2 * (1 + 7 * 16) and len(first.actions) == 7
    R._best_phase_gait.cache_clear()
    again = R.best_phase_gait("flat", family, 20, "sim2d", 2, keep=tmp_path)               # another run
    assert again.kept and (again.actions, again.full, again.walks) == (first.actions, first.full, first.walks)
    # it is the library's search: one pass from the family's best constant on the selection robots
    env = envs.make_env("flat")
    start = R.best_family_constant("flat", family, 20)
    best, (full, _) = R.phase_gait_search(env, family.selection(2), (start,) * 7, range(16), 20, echo=lambda *_: None)
    assert (tuple(best), full, start) == (first.actions, first.full, first.start)


def bipedq(*argv, cwd=None):
    return subprocess.run([*BIPEDQ, *map(str, argv)], capture_output=True, text=True, timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A family run started from a per-phase prior (3 episodes: only the files matter here)."""
    from bipedq.training import RunConfig, train
    out = tmp_path_factory.mktemp("run")
    cfg = RunConfig("daq", "flat", 3, 0, max_steps=20, robots="bioloid", selection_robots=2, finalists=1,
                    hyper={"decay_T": 5.0, "prior_action": [1, 13, 0, 14, 14, 14, 14], "prior_margin": 0.3})
    train(cfg, out, progress=False, generation=1)
    return out


def test_evaluate_prints_per_simulator_the_table_its_ablation_and_the_rivals(run_dir):
    done = bipedq("evaluate", run_dir, "--robots", "bioloid", "--count", "2", "--max-steps", "20",
                  "--search-robots", "2", "--sim", "sim2d,sim3d", "--disturbances", "pushes")
    assert done.returncode == 0, done.stderr
    out = done.stdout.splitlines()
    for sim in ("sim2d", "sim3d"):
        start = next(i for i, line in enumerate(out) if line.startswith(f"{sim}: 2 held-out robots"))
        block = out[start + 1:start + 17]
        assert "pushed by its held-out draw of 'pushes'" in out[start]
        names = [line.split("full episode")[0].strip() for line in block if "full episode" in line]
        assert names[:3] == ["table", "table, unpushed", "state-blind ablation"]
        assert names[3].startswith("constant action ") and names[4] == "actions 1,13,0,14,14,14,14"
        assert names[5].startswith("actions ")
        assert any("best per-phase gait on 2 selection robots" in line for line in block)
        assert any(line.startswith("  pushes survived (of 2): table ") and "| ablation " in line and
                   "| best constant " in line and "| prior " in line and "| best per-phase " in line
                   for line in block)
        beats = [line.split() for line in block if line.startswith("    ")]
        assert [b[0] for b in beats] == ["best", "prior", "best", "its"]
        assert all(row[-3] in ("yes", "no") and row[-1] in ("yes", "no") for row in beats[:3])
        assert any(line.startswith(f"  ({sim}: ") for line in out[start:])


def test_evaluate_traces_a_pushed_walk_and_plots_it(run_dir, tmp_path):
    png = tmp_path / "push.png"
    done = bipedq("evaluate", run_dir, "--robots", "bioloid", "--count", "3", "--disturbances", "pushes",
                  "--trace-push", "0", "--plot", png)
    assert done.returncode == 0, done.stderr
    assert "<- push" in done.stdout and f"wrote {png}" in done.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("given", ["no-such-set", "./missing.toml"])
def test_a_missing_disturbance_set_is_one_line_exit_2(run_dir, given, tmp_path):
    done = bipedq("evaluate", run_dir, "--robots", "bioloid", "--count", "2", "--disturbances", given, cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "disturbance set" in lines[0] and given.lstrip("./").split(".")[0] in lines[0], lines
