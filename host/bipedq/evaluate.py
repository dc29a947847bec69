"""Run a table's greedy policy in the simulator (sim2d or sim3d) exactly as the firmware runs it.

Per gait phase: s = the obs state, e = table.experience_for_stage(obs stage) for a KTL table
(else 0), a = table.greedy_action(e, phase, s), bias = table.bias_mean(e, phase, a) as the env's
bias_cdeg. Everything comes from the quantised table (DIR/table.bin as read back), never from
the learner's floats, so a HIL walk of the same table can be compared action by action.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bipedq.errors import UserError
from bipedq.learners import common
from bipedq import envs
from bipedq.training import episode_loop
from bipedq_core import task


@dataclass
class EvalResult:
    actions: list[int] = field(default_factory=list)       # one per gait phase run
    experiences: list[int] = field(default_factory=list)   # one per gait phase run
    distance_m: float = 0.0
    steps: int = 0
    fallen: bool = False
    crossed: bool = False     # the seesaw's far end reached: the episode ended there
    keys: list[tuple[int, int, int]] = field(default_factory=list)  # (phase, state, stage) read at each phase's start
    pushes: tuple = ()        # the pushes of the disturbances walked (sim2d.disturbances.Push), as drawn


def table_path(path: str | Path) -> Path:
    """DIR (a run folder) or DIR/table.bin -> the table file's path, with a clear error if there
    is none (a run not finished yet says how to continue it)."""
    path = Path(path)
    if path.is_dir():
        if not (path / "table.bin").exists() and (path / "checkpoint.npz").is_file():
            raise UserError(f"{path} holds a run not finished yet (checkpoint.npz, no table.bin: "
                            f"interrupted, or still training): continue it with `bipedq train "
                            f"--resume --out {path}`")
        path = path / "table.bin"
    if not path.is_file():
        raise UserError(f"{path}: no such table (train first: bipedq train ... --out DIR)")
    return path


def load_table(path: str | Path):
    """DIR or DIR/table.bin -> QuantisedTable, with a clear error if it is missing or bad."""
    from bipedq import tablefile
    return tablefile.read_table_file(table_path(path))


class FixedPolicy:
    """A policy that reads only the phase, the state and the seesaw stage and is the same for a
    whole walk (a table's greedy lookup, a constant or per-phase gait): obs -> (experience, env
    action) like any walk() policy, from choose(phase, state, stage). walk() walks it through
    the env's walk_fixed (the same phases, asked once per (phase, state, stage))."""

    def __init__(self, choose):
        self.choose = choose

    def __call__(self, obs: dict) -> tuple[int, dict]:
        return self.choose(int(obs["phase"]), int(obs["state"]), int(obs["stage"]))


def greedy_choice(table, phase: int, state: int, stage: int) -> tuple[int, dict]:
    """(experience, env action) the firmware takes with `table`: the stage's experience for a
    KTL table (else 0), its greedy action for the phase and state, and that action's bias mean."""
    e = table.experience_for_stage(stage) if table.is_ktl else 0
    a = table.greedy_action(e, phase, state)
    return e, {"action": a, "bias_cdeg": np.asarray(table.bias_mean(e, phase, a), dtype=float)}


def greedy_env_action(table, obs: dict) -> tuple[int, dict]:
    """greedy_choice on an observation."""
    return greedy_choice(table, int(obs["phase"]), int(obs["state"]), int(obs["stage"]))


def table_policy(table) -> FixedPolicy:
    """obs -> (experience, env action): the firmware's greedy lookup in `table`."""
    return FixedPolicy(lambda phase, state, stage: greedy_choice(table, phase, state, stage))


def constant_policy(action: int, bias_cdeg=None):
    """obs -> (0, env action): one paradigm action, zero bias (or `bias_cdeg`, 7 values),
    whatever the robot feels (the open-loop gait every table is judged against)."""
    return phase_gait_policy((action,) * common.PHASES, bias_cdeg)


def phase_gait_policy(actions, bias_cdeg=None):
    """obs -> (0, env action): actions[phase - 1] (one paradigm action per gait phase, phase 1
    first), zero bias (or `bias_cdeg`, 7 values, for every phase), whatever the robot feels: an
    open-loop gait a DAQ table can hold (DAQConfig.prior_action with one action per phase)."""
    bias = np.zeros(common.ELEMENTS) if bias_cdeg is None else np.asarray(bias_cdeg, dtype=float)
    env_actions = [{"action": int(a), "bias_cdeg": bias} for a in actions]
    return FixedPolicy(lambda phase, state, stage: (0, env_actions[phase - 1]))


def evaluate_table(table, terrain: str, seed: int = 0, max_steps: int | None = None,
                   env=None, reward_lambda: float = task.REWARD_LAMBDA, robot=None,
                   sim: str = "sim2d") -> EvalResult:
    """One greedy episode of `table` on `terrain` (max_steps defaults to the terrain's episode
    length: 300 flat, 100 otherwise), on `robot` (a sim2d.RobotParams) or the env's robot, in
    `sim` (sim2d or sim3d) unless an env is given."""
    return walk(table_policy(table), env or envs.make_env(terrain, reward_lambda, sim=sim), terrain,
                seed, max_steps, robot)


def walk(policy, env, terrain: str, seed: int = 0, max_steps: int | None = None,
         robot=None, disturbances=None) -> EvalResult:
    """One episode of `policy` (obs -> (experience, env action)) until a fall, the seesaw
    crossed or max_steps phases; disturbances: a sim2d.disturbances.EpisodeDisturbances to walk
    (reset's options["disturbances"]: a held-out draw), else the env's own (none by default)."""
    obs, info, result, max_steps = _start(env, terrain, seed, max_steps, robot, disturbances)
    if isinstance(policy, FixedPolicy) and hasattr(env, "walk_fixed") and not result.fallen:
        return _walk_fixed(policy, env, max_steps, result)
    _step_walk(policy, env, obs, max_steps, result)
    return result


def _start(env, terrain: str, seed: int, max_steps: int | None, robot, disturbances):
    """(obs, info, result, max_steps) of a walk from reset: the result knows whether the robot
    fell while settling (it walks nothing then) and the pushes drawn for the episode."""
    envs.check_terrain(terrain)
    max_steps = max_steps or task.EPISODE_STEPS[terrain]
    obs, info = envs.reset(env, seed, robot, disturbances)
    result = EvalResult(fallen=bool(info.get("fallen", False)))
    drawn = getattr(env, "episode_disturbances", None)
    result.pushes = tuple(drawn.pushes) if drawn is not None else ()
    return obs, info, result, max_steps


def _step_walk(policy, env, obs: dict, max_steps: int, result: EvalResult, after_phase=None) -> dict:
    """walk()'s loop through env.step, filling `result`; after_phase(obs, action, info) is told
    each phase walked (the observation it was chosen on). Returns the last observation."""
    while result.steps < max_steps and not result.fallen:
        e, action = policy(obs)
        result.keys.append((int(obs["phase"]), int(obs["state"]), int(obs["stage"])))
        chosen_on = obs
        obs, reward, terminated, truncated, info = env.step(action)
        if after_phase is not None:
            after_phase(chosen_on, action, info)
        result.actions.append(action["action"])
        result.experiences.append(e)
        result.steps += 1
        result.distance_m = float(info.get("distance_m", 0.0))
        result.fallen = bool(info.get("fallen", terminated))
        result.crossed = bool(info.get("crossed", False))
        if terminated or truncated:
            break
    return obs


def _walk_fixed(policy: FixedPolicy, env, max_steps: int, result: EvalResult) -> EvalResult:
    """walk()'s loop through env.walk_fixed (sim2d's and sim3d's env): the same phases."""
    chosen = {}

    def act(phase: int, state: int, stage: int) -> dict:
        e, action = policy.choose(phase, state, stage)
        chosen[phase, state, stage] = (e, action["action"])
        return action
    keys = []
    result.steps, _, result.distance_m = episode_loop.walk_fixed(env, act, max_steps, keys)
    result.experiences = [chosen[k][0] for k in keys]
    result.actions = [chosen[k][1] for k in keys]
    result.keys = keys
    result.fallen, result.crossed = env.fallen, env.crossed
    return result


# ---- the state-blind ablation ----
def modal_states(results) -> tuple[int, ...]:
    """The most visited state of each gait phase (phase 1 first) over walks (EvalResults): at
    the start of every phase walked the state the policy read, counted per phase, the most
    frequent kept (the lowest state on a tie). A phase no walk reached takes the most visited
    state of all phases (none walked at all: the centre of the sole, chain.grid_state(0, 0))."""
    from bipedq_core import chain
    counts = np.zeros((common.PHASES, common.STATES), dtype=np.int64)
    for r in results:
        for phase, state, _ in r.keys:
            counts[phase - 1, state] += 1
    overall = counts.sum(axis=0)
    fallback = int(np.argmax(overall)) if overall.any() else chain.grid_state(0, 0)
    return tuple(int(np.argmax(row)) if row.any() else fallback for row in counts)


def state_blind(policy, modal) -> FixedPolicy:
    """The ablation of a policy's feedback: `policy` (a FixedPolicy, or a table: its greedy
    lookup) asked, at every phase, with the state it would read replaced by that phase's
    `modal` state (modal_states(), one per phase, phase 1 first) whatever the robot feels; the
    phase and the seesaw stage as walked. Over a table's own walks its modal states make the
    ablation the table's own open-loop gait: what it does where it mostly is, without looking."""
    if not isinstance(policy, FixedPolicy):
        policy = table_policy(policy)
    modal = tuple(int(s) for s in modal)
    if len(modal) != common.PHASES:
        raise ValueError(f"modal states: one per gait phase ({common.PHASES}), got {len(modal)}")
    choose = policy.choose
    return FixedPolicy(lambda phase, state, stage: choose(phase, modal[phase - 1], stage))


# ---- one pushed walk, phase by phase ----
@dataclass
class PhaseRecord:
    """One gait phase of a traced walk: what the policy read at its start and what it did."""
    step: int                 # phases walked before it
    phase: int                # gait phase 1..7
    state: int                # the ZMP state read (0..80; 81 fallen)
    stage: int
    support_foot: int
    zmp_x_mm: float           # the ZMP under the support foot at the phase's start: across the sole
    zmp_y_mm: float           # ... and along it (+ toward the toe)
    action: int
    push: dict | None = None  # the push applied at this phase's start (info['disturbances']' record)


@dataclass
class Trace:
    name: str
    phases: list[PhaseRecord]
    result: EvalResult
    end: PhaseRecord | None = None   # the state after the last phase (action -1): fallen, or walking on
    open_loop: tuple | None = None   # the action its state-blind ablation takes in each phase (plot_traces
                                     # marks the phases where the state made this walk's action another)


def trace_walk(policy, env, terrain: str, seed: int = 0, max_steps: int | None = None, robot=None,
               disturbances=None, name: str = "") -> Trace:
    """walk() phase by phase through env.step, recording each phase's ZMP, state and action and
    the push applied at its start (the same walk as walk()'s: env.step and walk_fixed walk alike)."""
    obs, info, result, max_steps = _start(env, terrain, seed, max_steps, robot, disturbances)
    records = []
    applied = len(info.get("disturbances", ()))

    def record(obs, action: int) -> PhaseRecord:
        zmp = np.asarray(obs["zmp_dmm"], dtype=float) / 10.0
        return PhaseRecord(len(records), int(obs["phase"]), int(obs["state"]), int(obs["stage"]),
                           int(obs["support_foot"]), float(zmp[0]), float(zmp[1]), action)

    def after_phase(chosen_on: dict, action: dict, info: dict) -> None:
        nonlocal applied
        rec = record(chosen_on, int(action["action"]))
        log = info.get("disturbances", ())
        pushes = [d for d in log[applied:] if d.get("kind") == "push"]
        applied = len(log)
        rec.push = pushes[0] if pushes else None
        records.append(rec)
    obs = _step_walk(policy, env, obs, max_steps, result, after_phase)
    return Trace(name, records, result, record(obs, -1) if records else None)


def plot_traces(traces, path: str | Path, title: str = "", window: tuple[int, int] = (15, 35)) -> Path:
    """A PNG of traced walks of the same pushed episode (trace_walk): the ZMP under the support
    foot at each phase's start (across and along the sole), the state read and the action
    taken, phase by phase from window[0] phases before the push to window[1] after it (the
    whole walk without one), the push marked and a fall's last phase crossed. traces: a list
    (one column) or {column title: list} (one column each, e.g. per simulator)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    columns = traces if isinstance(traces, dict) else {"": list(traces)}
    fig, grid = plt.subplots(4, len(columns), figsize=(8.5 * len(columns), 9), sharex="col", squeeze=False,
                             gridspec_kw={"height_ratios": [1, 1, 1, 1.4]})
    for col, (name, group) in enumerate(columns.items()):
        _plot_column(grid[:, col], name, group, window)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_column(axes, name: str, traces: list[Trace], window: tuple[int, int]) -> None:
    from bipedq_core import profile as P
    push_at = next((r.step for t in traces for r in t.phases if r.push), None)
    push = next((r.push for t in traces for r in t.phases if r.push), None)
    longest = max((len(t.phases) for t in traces), default=0)
    lo, hi = (0, longest) if push_at is None else (max(0, push_at - window[0]), push_at + window[1])
    styles = [dict(color="tab:blue", lw=1.8, marker="o", ms=3.5), dict(color="tab:orange", lw=1.2, ls="--", marker="s", ms=3),
              dict(color="tab:green", lw=1.0, ls=":", marker="^", ms=3), dict(color="tab:gray", lw=1.0, ls="-.")]
    used = sorted({r.action for t in traces for r in t.phases if lo <= r.step <= hi})
    row = {a: i for i, a in enumerate(used)}          # the action panel: one row per action taken
    offsets = [0.0, 0.12, -0.12, 0.24]
    for n, (t, style) in enumerate(zip(traces, styles * 4)):
        rows = [r for r in t.phases + ([t.end] if t.end else []) if lo <= r.step <= hi]
        if not rows:
            continue
        x = [r.step for r in rows]
        fate = "fell" if t.result.fallen else ("crossed" if t.result.crossed else "walked on")
        label = f"{t.name}: {fate} after {t.result.steps} phases, {t.result.distance_m:.2f} m"
        axes[0].plot(x, [r.zmp_x_mm for r in rows], label=label, **style)
        axes[1].plot(x, [r.zmp_y_mm for r in rows], **style)
        axes[2].plot(x, [r.state for r in rows], **style)
        acts = [(r.step, row[r.action] + offsets[n % 4]) for r in rows if r.action >= 0]
        if acts:
            axes[3].step([s for s, _ in acts] + [acts[-1][0] + 1], [a for _, a in acts] + [acts[-1][1]],
                         where="post", **{**style, "marker": None})
        if t.open_loop is not None:       # where the state changed the action: not the open-loop gait's
            fed = [(r.step, row[r.action]) for r in rows if r.action >= 0 and r.action != t.open_loop[r.phase - 1]]
            if fed:
                axes[3].plot([s + 0.5 for s, _ in fed], [a + offsets[n % 4] for _, a in fed], ls="none",
                             marker="D", ms=6, mfc="none", mec=style["color"], mew=1.5,
                             label="table: the state changed the action (not its ablation's)")
        if t.result.fallen and t.end is not None and lo <= t.end.step <= hi:
            for ax, v in zip(axes[:3], (t.end.zmp_x_mm, t.end.zmp_y_mm, t.end.state)):
                ax.plot([t.end.step], [v], marker="X", ms=12, color=style["color"], ls="none")
    if push_at is not None:
        for ax in axes:
            ax.axvline(push_at, color="tab:red", lw=1.2, alpha=0.8)
        axes[3].text(0.99, 0.97, f"push at phase {push_at} (gait phase {push['phase']}): {push['impulse_Ns']:.2f} N s "
                     f"toward {push['direction_deg']:.0f} deg\n({push['sagittal_Ns']:+.2f} forward, "
                     f"{push['lateral_Ns']:+.2f} left)", transform=axes[3].transAxes, ha="right", va="top",
                     color="tab:red", fontsize=8, bbox=dict(fc="white", ec="tab:red", alpha=0.85, lw=0.6))
    axes[0].set_ylabel("ZMP across\nthe sole (mm)")
    axes[1].set_ylabel("ZMP along\nthe sole (mm)")
    axes[2].set_ylabel("ZMP state\n(0-80; 81 fallen)")
    axes[3].set_ylabel("action taken")
    axes[3].set_yticks(range(len(used)), [f"{a} {P.ACTIONS_NAMES[a]}" for a in used], fontsize=8)
    axes[3].set_ylim(-0.5, len(used) - 0.5)
    axes[3].set_xlabel("gait phases walked (red: the push, at the start of that phase; X: a fall)")
    for ax in axes:
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    h3, l3 = axes[3].get_legend_handles_labels()
    axes[0].legend(handles + h3[:1], labels + l3[:1], fontsize=8, loc="lower left", bbox_to_anchor=(0, 1.02),
                   frameon=False)
    if name:
        axes[0].set_title(name, fontsize=10, loc="right")
