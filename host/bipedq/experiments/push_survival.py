"""`python -m bipedq.experiments.push_survival [SET] [--sim sim2d|sim3d] [--action N]`: the share of the
nominal robot's pushed walks that a constant gait survives, per push magnitude. The walks are
the set's held-out episodes (sim2d.disturbances), each walked at every magnitude with its own
step and direction; a walk survives when it goes all its phases without falling. The figures
of docs/sim2d.md, "Disturbances"."""
from __future__ import annotations

import argparse

import numpy as np

from sim2d.disturbances import SIMULATORS, EpisodeDisturbances, Push, load_disturbances


def in_plane(episode: EpisodeDisturbances, plane: str) -> EpisodeDisturbances:
    """The episode with each push turned into one plane at its full magnitude, the way its own
    component there points: sagittal (forward or back) or lateral (left or right); "both" as is."""
    if plane == "both":
        return episode
    def turned(p: Push) -> Push:
        if plane == "sagittal":
            return Push.toward(p.step, p.impulse_Ns, "forward" if p.sagittal_Ns >= 0 else "backward")
        return Push.toward(p.step, p.impulse_Ns, "left" if p.lateral_Ns >= 0 else "right")
    return EpisodeDisturbances(tuple(turned(p) for p in episode.pushes), episode.ground, episode.set_name,
                               episode.simulator)


def survival(disturbances="pushes", impulses_Ns=(0.25, 0.5, 0.75, 1.0, 1.25, 1.5), walks: int = 50,
             action: int = 14, simulator: str = "sim2d", terrain: str = "flat", phases: int = 300,
             seed: int = 0, plane: str = "both") -> list[tuple[float, int, int]]:
    """For each impulse: (impulse, walks that went `phases` phases without falling, walks) of the
    nominal robot walking paradigm action `action` held constant (zero bias), pushed by the set's
    held-out episodes (seed `seed`) with every push at that impulse; an impulse of None walks
    the episodes as drawn (each push at its own magnitude, within the set's range). plane:
    in_plane's, the pushes turned into one plane."""
    dset = load_disturbances(disturbances)
    if simulator == "sim3d":
        from sim3d.env import Bioloid3DEnv as Env
    else:
        from sim2d.env import BioloidEnv as Env
    env = Env(terrain, disturbances=dset)
    episodes = [in_plane(e, plane) for e in dset.held_out(walks, seed, simulator)]
    action_ = {"action": action, "bias_cdeg": np.zeros(7)}
    out = []
    for impulse in impulses_Ns:
        survived = 0
        for k, episode in enumerate(episodes):
            walked_episode = episode if impulse is None else episode.at_impulse(impulse)
            env.reset(seed=k, options={"disturbances": walked_episode})
            walked, _ = env.walk_fixed(lambda *key: action_, phases)
            survived += walked == phases and not env.fallen
        out.append((impulse, survived, walks))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bipedq.experiments.push_survival", description=__doc__.split("\n\n")[0])
    ap.add_argument("set", nargs="?", default="pushes", help="a disturbance set's name or path (default: pushes)")
    ap.add_argument("--sim", choices=SIMULATORS, default="sim2d")
    ap.add_argument("--action", type=int, default=14, help="paradigm action held constant (default 14, SE_short)")
    ap.add_argument("--impulses", default="0,0.25,0.5,0.75,1.0,1.25,1.5",
                    help="N s, comma-separated (the walks as drawn, at the set's own magnitudes, come last)")
    ap.add_argument("--walks", type=int, default=50)
    ap.add_argument("--phases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0, help="the held-out stream's seed")
    ap.add_argument("--plane", choices=("both", "sagittal", "lateral"), default="both",
                    help="turn each push into this plane at its full magnitude (default: as drawn)")
    args = ap.parse_args(argv)
    impulses = [float(x) for x in args.impulses.split(",") if x] + [None]
    rows = survival(args.set, impulses, args.walks, args.action, args.sim, phases=args.phases, seed=args.seed,
                    plane=args.plane)
    print(f"{args.sim}, nominal robot, constant action {args.action}, {args.walks} held-out draws of "
          f"{args.set!r} (seed {args.seed}), {args.phases} phases"
          + (f", pushes turned {args.plane}" if args.plane != "both" else "") + ":")
    for impulse, survived, walks in rows:
        what = "as drawn " if impulse is None else f"{impulse:5.2f} N s"
        print(f"  {what}: {survived:3d}/{walks} survive ({100.0 * survived / walks:5.1f}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
