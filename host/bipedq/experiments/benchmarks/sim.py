"""sim2d and sim3d speed: models vs real time, env step overhead vs raw space.step (and BipedalWalker-v3 if box2d is installed)

Figures from one run on one core (CPU time of this process, so other load on the machine
disturbs them less), all three walking the same open-loop gait on flat ground:
- raw: the same bodies' pymunk space.step calls alone (both planes), goals set per phase;
- model: sim2d.model.control_cycle() (coupling, physics, sensors) and the fall check, as the
  virtual robot runs it, in multiples of real time (one control period = 10 ms);
- env: BioloidEnv.step (one gait phase) per control cycle, and its ratio to raw; also on a
  robot of the bioloid family (sensor noise drawn every period), the robots training walks;
- sim3d: the MuJoCo robot's control_cycle and Bioloid3DEnv.step on the same gait, beside sim2d
  (issue 13's target: >= 100x real time per core).
"""
from __future__ import annotations

import time


def _bipedal_walker(steps: int) -> float | None:
    try:
        import gymnasium as gym
        env = gym.make("BipedalWalker-v3")
    except Exception:  # box2d missing: the reference is optional
        return None
    env.reset(seed=0)
    t0 = time.process_time()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    per_step = (time.process_time() - t0) / steps
    return (1.0 / env.metadata.get("render_fps", 50)) / per_step


def _gait_goals(action: int):
    from bipedq_core import chain
    from bipedq_core import profile as P
    return [chain.goal_positions(P.GAIT_KEYFRAMES[k], chain.element_angles_cdeg(action, [0] * 7))
            for k in range(7)]


def _walk(cycles: int, per_phase, per_cycle, restart) -> float:
    """Seconds per control cycle of the open-loop gait, restarting (untimed) after a fall."""
    from bipedq_core import profile as P
    done, spent, phase = 0, 0.0, 1
    state = restart()
    while done < cycles:
        t0 = time.process_time()
        per_phase(state, phase)
        fallen = False
        for _ in range(P.GAIT_PHASE_CYCLES[phase - 1]):
            fallen = per_cycle(state)
            if fallen:
                break
        spent += time.process_time() - t0
        done += P.GAIT_PHASE_CYCLES[phase - 1]
        phase = 2 if phase == 7 else phase + 1
        if fallen:
            state, phase = restart(), 1
    return spent / done


def _env_s_per_cycle(env, action: int, cycles: int) -> float:
    """Seconds per control cycle of env.step on `action` (one gait phase per step) over at least
    `cycles` control cycles, resetting (untimed) at each episode's end."""
    import numpy as np
    act = {"action": action, "bias_cdeg": np.zeros(7, np.float32)}
    spent, done = 0.0, 0
    env.reset(seed=0)
    while done < cycles:
        before = env.model.cycles
        t0 = time.process_time()
        _, _, term, _, _ = env.step(act)
        spent += time.process_time() - t0
        done += max(1, env.model.cycles - before)
        if term:
            env.reset(seed=0)  # resets are not timed
    return spent / done


def run(args) -> int:
    from sim2d import model as M
    from sim2d.env import BioloidEnv
    from sim2d.model import fallen_by_registers

    cycles = 2000 if getattr(args, "quick", False) else 10000
    period_s = M.CONTROL_PERIOD_S
    action = 12                                  # S_short: walks the whole episode on flat
    goals = _gait_goals(action)

    def new_model():
        return {"m": M.BipedModel("flat")}

    # raw: the same bodies and the same gait, pymunk space.step only (goals set per phase)
    def raw_phase(st, phase):
        st["m"].set_goals(goals[phase - 1])
        st["spaces"] = (st["m"].sag.space, st["m"].lat.space)

    def raw_cycle(st):
        sag, lat = st["spaces"]
        physics = st["m"].physics
        for _ in range(physics.substeps):
            sag.step(physics.physics_dt_s)
            lat.step(physics.physics_dt_s)
        return False

    def model_phase(st, phase):
        st["g"] = goals[phase - 1]

    def model_cycle(st):
        return fallen_by_registers(*M.control_cycle(st["m"], st["g"]))

    raw_s = _walk(cycles, raw_phase, raw_cycle, new_model)
    model_s = _walk(cycles, model_phase, model_cycle, new_model)

    env = BioloidEnv("flat")
    env_s = _env_s_per_cycle(env, action, cycles)
    family_s = _env_s_per_cycle(BioloidEnv("flat", robots="bioloid"), action, cycles)

    bodies = len(env.model.sag.space.bodies) + len(env.model.lat.space.bodies)
    path = "C hot path" if env.model.accelerated else "pure Python"
    print(f"open-loop gait on flat ground, {bodies} bodies, {env.model.physics.substeps} physics step(s) per "
          f"10 ms control period, {path}, {cycles} cycles each:")
    print(f"  raw space.step, same bodies and gait: {raw_s * 1e6:6.1f} us/cycle = "
          f"{period_s / raw_s:5.0f}x real time")
    print(f"  coupled model (control_cycle):        {model_s * 1e6:6.1f} us/cycle = "
          f"{period_s / model_s:5.0f}x real time")
    print(f"  env step (one phase = 10 cycles):     {env_s * 1e6:6.1f} us/cycle = "
          f"{period_s / env_s:5.0f}x real time = {env_s / raw_s:4.2f}x raw space.step")
    print(f"  env step, a bioloid family robot:     {family_s * 1e6:6.1f} us/cycle = "
          f"{period_s / family_s:5.0f}x real time = {family_s / raw_s:4.2f}x raw space.step")
    _sim3d(cycles, goals, action, period_s, model_s)
    walker = _bipedal_walker(400 if getattr(args, "quick", False) else 2000)
    if walker is not None:
        print(f"  BipedalWalker-v3 (Box2D):             {walker:5.0f}x real time")
    else:
        print("  BipedalWalker-v3: not measured (box2d not installed)")
    return 0


def _sim3d(cycles: int, goals, action: int, period_s: float, sim2d_model_s: float) -> None:
    """sim3d's model and env on the same open-loop gait, as multiples of real time and of sim2d."""
    try:
        from sim3d.env import Bioloid3DEnv
        from sim3d.model import Bioloid3D, control_cycle
    except ImportError as e:
        print(f"  sim3d: not measured ({e})")
        return
    from sim2d.model import fallen_by_registers

    def model_phase(st, phase):
        st["g"] = goals[phase - 1]

    def model_cycle(st):
        return fallen_by_registers(*control_cycle(st["m"], st["g"]))

    model_s = _walk(cycles, model_phase, model_cycle, lambda: {"m": Bioloid3D("flat")})
    env_s = _env_s_per_cycle(Bioloid3DEnv("flat"), action, cycles)
    print(f"  sim3d model (MuJoCo control_cycle):   {model_s * 1e6:6.1f} us/cycle = "
          f"{period_s / model_s:5.0f}x real time = {model_s / sim2d_model_s:4.1f}x sim2d's model")
    print(f"  sim3d env step:                       {env_s * 1e6:6.1f} us/cycle = "
          f"{period_s / env_s:5.0f}x real time")
