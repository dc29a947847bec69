"""The simulators a run trains and walks on, as the product sees them: the terrains, sim2d or
sim3d (or both: run_sims), a robot family, a disturbance set, and an env made from those
(sim2d.BioloidEnv or sim3d's Bioloid3DEnv, the same spaces, reward and walks)."""
from __future__ import annotations

from bipedq.errors import UserError
from bipedq_core.task import EPISODE_STEPS, REWARD_LAMBDA

TERRAINS = tuple(EPISODE_STEPS)


def check_terrain(terrain: str, allowed: tuple[str, ...] = TERRAINS) -> str:
    if terrain not in allowed:
        raise UserError(f"unknown terrain {terrain!r}: choose one of {', '.join(allowed)}")
    return terrain


# The simulators a run can train and walk on: sim2d (the model the tables are trained on) and
# sim3d (an independent MuJoCo robot that was never fitted to them: docs/sim3d.md).
SIMS = ("sim2d", "sim3d")


def check_sim(sim: str) -> str:
    """`sim`, or a UserError naming the choices (and what to install when sim3d's MuJoCo is
    missing)."""
    if sim not in SIMS:
        raise UserError(f"unknown simulator {sim!r}: choose one of {', '.join(SIMS)}")
    if sim == "sim3d":
        try:
            import sim3d  # noqa: F401
        except ImportError as e:
            raise UserError(f"sim3d needs MuJoCo (pip install mujoco, or make setup): {e}") from None
    return sim


def run_sims(sim: str) -> tuple[str, ...]:
    """The simulators a run's `sim` names: one ("sim2d", "sim3d") or both, comma separated
    ("sim2d,sim3d": one learner trained on episodes of each, bipedq.training.config.RunConfig),
    in SIMS' order whatever the order given; UserError for an unknown or repeated one."""
    names = [s.strip() for s in sim.split(",")]
    for s in names:
        check_sim(s)
    if len(set(names)) != len(names):
        raise UserError(f"simulator list {sim!r} names one twice: give each of {', '.join(SIMS)} once")
    return tuple(s for s in SIMS if s in names)


def make_env(terrain: str, reward_lambda: float = REWARD_LAMBDA, robots=None, sim: str = "sim2d",
             disturbances=None):
    """The simulator's env without its TimeLimit wrapper: the episode loop caps steps itself.
    robots: a robot family (name, path or sim2d.family.RobotFamily): a new robot each reset.
    sim: "sim2d" (pymunk) or "sim3d" (MuJoCo), the same observations, actions and rewards.
    disturbances: a disturbance set (sim2d.disturbances.DisturbanceSet, or a name or path:
    load_disturbances) whose draw each reset walks, with this simulator's magnitudes."""
    check_terrain(terrain)
    check_sim(sim)
    extra = {} if disturbances is None else {"disturbances": load_disturbances(disturbances)}
    if sim == "sim3d":
        import sim3d.env
        return sim3d.env.Bioloid3DEnv(terrain=terrain, reward_lambda=reward_lambda, robots=robots, **extra)
    import sim2d  # heavy (pymunk); imported only when a run starts
    return sim2d.BioloidEnv(terrain=terrain, reward_lambda=reward_lambda, robots=robots, **extra)


def load_disturbances(name_or_path, terrain: str | None = None):
    """A disturbance set (--disturbances: configs/disturbances/NAME.toml, or a path,
    bipedq.datafiles.disturbance_file), or a UserError naming the file and the field that is
    wrong; on the seesaw (terrain) a set that changes the ground is refused, as the env does."""
    from sim2d.disturbances import DisturbanceError, DisturbanceSet
    from sim2d.disturbances import load_disturbances as load
    if isinstance(name_or_path, DisturbanceSet):
        dset = name_or_path
    else:
        from bipedq import datafiles
        try:
            dset = load(datafiles.disturbance_file(name_or_path))
        except DisturbanceError as e:
            raise UserError(str(e)) from None
    if terrain == "seesaw" and dset.has_ground:
        raise UserError(f"disturbance set {dset.name!r} ({dset.source}) changes the ground: it applies "
                        "to flat ground and the slopes, not the seesaw")
    return dset


def load_robot_family(name_or_path):
    """A sim2d robot family, or a UserError naming the file and the field that is wrong."""
    from sim2d.family import FamilyError, load_family
    try:
        return load_family(name_or_path)
    except FamilyError as e:
        raise UserError(str(e)) from None


def reset(env, seed: int, robot=None, disturbances=None):
    """env.reset(seed=...), walking `robot` (a sim2d.RobotParams) and `disturbances` (a
    sim2d.disturbances.EpisodeDisturbances) this episode when given: any Gymnasium env works,
    and only a sim2d (or sim3d) env need know those options."""
    options = {k: v for k, v in (("robot", robot), ("disturbances", disturbances)) if v is not None}
    if not options:
        return env.reset(seed=seed)
    return env.reset(seed=seed, options=options)
