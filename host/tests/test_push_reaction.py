"""bipedq.experiments.push_reaction: the bound on what one action per phase can save after a push,
on a tiny budget (the figures are docs/experiments/feedback-after-a-push.md's)."""
from __future__ import annotations

from bipedq.experiments import push_reaction

GAIT = [1, 13, 0, 14, 14, 14, 14]


def test_the_bound_counts_falls_and_what_saves_them():
    out = push_reaction.bound(GAIT, count=8, steps=60, scale=1.5, pairs=False)
    assert out["walks"] == 8 and out["fell"] > 0
    kinds = [k for k in out if k not in ("walks", "fell")]
    assert len(kinds) == len(push_reaction.WINDOWS)
    assert all(0 <= out[k] <= out["fell"] for k in kinds)


def test_without_a_push_there_is_nothing_to_save():
    out = push_reaction.bound(GAIT, count=4, steps=60, scale=0.0, pairs=False)
    assert out["fell"] == 0 and all(v == 0 for k, v in out.items() if k not in ("walks", "fell"))


def test_a_reaction_that_is_the_gait_itself_saves_nothing():
    # the walk react() leaves alone is the gait's own: it falls where the gait fell
    env = push_reaction.envs.make_env("flat")
    from sim2d.disturbances import load_disturbances
    robot = push_reaction.envs.load_robot_family("bioloid").held_out(1, 0)[0]
    episode = load_disturbances("pushes").held_out(1, 0)[0].at_impulse(2.0)
    steps = episode.pushes[0].step + 40
    alone = push_reaction.walk(env, GAIT, robot, episode, None, steps)
    assert alone < 0, "a 2 N s push fells the gait"
    assert push_reaction.walk(env, GAIT, robot, episode, lambda k: None, steps) == alone
    assert push_reaction.walk(env, GAIT, robot, episode.at_impulse(0.0), None, steps) == steps
