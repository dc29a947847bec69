"""DIR/table.bin after training: the quantised table (what the firmware runs) keeps the
learner's greedy policy and bias means; KTL tables stack their experiences; bad experience
tables are refused with one clear line. Runs on the learners' stand-in env (learners_toyenv)."""
from __future__ import annotations

import numpy as np
import pytest

from bipedq import tablefile
from bipedq.cli import main
from bipedq.evaluate import evaluate_table
from bipedq.learners.caq import CAQ
from bipedq.learners.common import Policy
from bipedq.learners.daq import DAQ
from bipedq.learners.ktl import KTL, Experience
from bipedq.training import RunConfig, read_checkpoint, train
from learners_toyenv import toy_factory


def _run(out, algo="caq", terrain="flat", episodes=40, **kw):
    cfg = RunConfig(algo=algo, terrain=terrain, episodes=episodes, seed=2, hyper={"decay_T": 15.0}, **kw)
    train(cfg, out, progress=False, env_factory=toy_factory, generation=7)
    meta, last = read_checkpoint(out / "checkpoint.npz")
    # the exported policy: the best evaluated one, or the last where none was evaluated (KTL
    # over one experience)
    return tablefile.read_table_file(out / "table.bin"), meta.get("best_arrays", last)


@pytest.mark.parametrize("algo", ["daq", "caq"])
def test_export_writes_the_runs_best_policy_with_its_greedy_actions(tmp_path, algo):
    # The file's own round trip (quantisation, rounding of Bm and Bv) is test_protocol_tablefile's;
    # here: the table holds the run's best policy, its near-ties separated so no greedy action flips.
    table, learned = _run(tmp_path / algo, algo=algo)
    q = learned["q"]
    assert table.experiences == 1 and not table.is_ktl and table.generation == 7
    got = np.array([[table.greedy_action(0, p, s) for s in range(82)] for p in range(1, 8)])
    assert np.array_equal(got, q.argmax(axis=-1))
    assert np.abs(table.q[0] - q).max() < 0.05  # separating the near-ties moved no Q far
    if algo == "caq":
        assert np.any(table.bias_mean_cdeg[0] != 0)
        assert np.abs(table.bias_mean_cdeg[0] - learned["bias_mean_cdeg"]).max() <= 0.5  # the learner's Bm


def test_every_learner_exports_one_policy_with_an_experience_axis():
    experiences = [Experience.constant(a) for a in (2, 12)]
    for learner, e, ktl in ((DAQ(), 1, False), (CAQ(), 1, False), (experiences[0], 1, False),
                            (KTL(experiences), 2, True)):
        p = learner.policy()
        assert isinstance(p, Policy) and p.experiences == e
        assert p.q.shape == (e, 7, 82, 16)
        assert p.bias_mean_cdeg.shape == p.bias_var.shape == (e, 7, 16, 7)
        assert (p.ktl_q is not None) == ktl and (not ktl or p.ktl_q.shape == (3, e))
    with pytest.raises(ValueError, match="bias_var has shape"):
        Policy(np.zeros((1, 7, 82, 16)), np.zeros((1, 7, 16, 7)), np.zeros((7, 16, 7)))


def test_evaluate_follows_the_quantised_table(tmp_path):
    table, _ = _run(tmp_path / "e")
    env = toy_factory("flat", 0.3)
    r = evaluate_table(table, "flat", seed=4, env=env, max_steps=50)
    assert 0 < r.steps <= 50 and len(r.actions) == r.steps and set(r.experiences) == {0}
    # replay by hand: the same env seed and the table's own choices give the same actions
    obs, _ = env.reset(seed=4)
    for a in r.actions:
        want = table.greedy_action(0, int(obs["phase"]), int(obs["state"]))
        assert a == want
        obs, *_ = env.step({"action": a, "bias_cdeg": np.array(table.bias_mean(0, int(obs["phase"]), a), float)})


def test_ktl_table_stacks_experiences_and_picks_per_stage(tmp_path):
    dirs = []
    for terrain in ("flat", "uphill", "downhill"):
        _run(tmp_path / terrain, terrain=terrain, episodes=20)
        dirs.append(str(tmp_path / terrain))
    table, learned = _run(tmp_path / "ktl", algo="ktl", terrain="seesaw", episodes=15, experiences=dirs)
    assert table.is_ktl and table.experiences == 3 and table.ktl_stages == 3
    for stage in range(3):
        assert table.experience_for_stage(stage) == int(np.argmax(learned["ktl_q"][stage]))
    for e, d in enumerate(dirs):
        source = tablefile.read_table_file(f"{d}/table.bin")
        assert np.array_equal(table.bias_mean_cdeg[e], source.bias_mean_cdeg[0])
        assert all(table.greedy_action(e, p, s) == source.greedy_action(0, p, s)
                   for p in range(1, 8) for s in range(82))


def test_bad_experience_tables_are_refused_in_one_line(tmp_path, capsys):
    _run(tmp_path / "ok", episodes=5)
    (tmp_path / "bad").mkdir()
    data = bytearray((tmp_path / "ok" / "table.bin").read_bytes())
    data[-1] ^= 0xFF
    (tmp_path / "bad" / "table.bin").write_bytes(bytes(data))
    _run(tmp_path / "k", algo="ktl", terrain="seesaw", episodes=2, experiences=[str(tmp_path / "ok")])
    for bad, words in ((tmp_path / "bad", "corrupt"), (tmp_path / "k", "KTL table")):
        code = main(["train", "--algo", "ktl", "--terrain", "seesaw", "--episodes", "2",
                     "--experience", str(bad), "--out", str(tmp_path / "never")])
        err = capsys.readouterr().err.strip()
        assert code == 2 and words in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "never" / "table.bin").exists()
