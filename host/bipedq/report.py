"""The replication report: train the paper's experiments over several seeds (in parallel
processes), then draw Figs. 14-19 and Table 2 and write docs/replication.md.

Runs live under runs/report-{full,quick}/<experiment>/seed<k>/; a finished run found there is
reused, an unfinished one resumed, so a report can be re-drawn without retraining.
"""
from __future__ import annotations

import dataclasses
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bipedq.learners.trainer import RunConfig, read_checkpoint, read_log, train

PAPER_EPISODES = 2500
KTL_EPISODES = 100


@dataclass(frozen=True)
class Schedule:
    name: str
    flat_episodes: int
    slope_episodes: int
    seesaw_episodes: int
    seeds: int

    @property
    def decay_T(self) -> float:
        """Exploration decay scaled with the schedule (300 at the paper's 2500 episodes)."""
        return 300.0 * self.flat_episodes / PAPER_EPISODES


FULL = Schedule("full", PAPER_EPISODES, PAPER_EPISODES, KTL_EPISODES, seeds=3)
QUICK = Schedule("quick", 300, 300, 50, seeds=2)

CAQ_EXPERIMENTS = {"flat_caq": ("caq", "flat"), "flat_daq": ("daq", "flat"),
                   "uphill_caq": ("caq", "uphill"), "downhill_caq": ("caq", "downhill")}
EXPERIENCES = ("flat_caq", "uphill_caq", "downhill_caq")   # KTL's experience order


def _job(args: tuple[dict, str]) -> tuple[str, float]:
    """One training run in a worker process: reuse, resume or start it. Returns (dir, wall s)."""
    cfg_dict, out = args
    cfg = RunConfig(**cfg_dict)
    out_path = Path(out)
    t0 = time.perf_counter()
    ckpt = out_path / "checkpoint.npz"
    if ckpt.exists():
        done = read_checkpoint(ckpt)[0]["episodes_done"]
        if done >= cfg.episodes and (out_path / "table.bin").exists():
            return out, 0.0
        train(cfg, out_path, resume=True, progress=False)
    else:
        train(cfg, out_path, progress=False)
    return out, time.perf_counter() - t0


def plan(schedule: Schedule, runs: Path) -> tuple[list, list]:
    """(stage-1 jobs: the CAQ/DAQ runs, stage-2 jobs: KTL and each experience alone on the seesaw)."""
    first, second = [], []
    for seed in range(schedule.seeds):
        for name, (algo, terrain) in CAQ_EXPERIMENTS.items():
            episodes = schedule.flat_episodes if terrain == "flat" else schedule.slope_episodes
            cfg = RunConfig(algo, terrain, episodes, seed, hyper={"decay_T": schedule.decay_T})
            first.append((dataclasses.asdict(cfg), str(runs / name / f"seed{seed}")))
        exp_dirs = [str(runs / e / f"seed{seed}") for e in EXPERIENCES]
        for name, dirs in [("seesaw_ktl", exp_dirs)] + [
                (f"seesaw_only_{e.split('_')[0]}", [d]) for e, d in zip(EXPERIENCES, exp_dirs)]:
            cfg = RunConfig("ktl", "seesaw", schedule.seesaw_episodes, seed, experiences=dirs)
            second.append((dataclasses.asdict(cfg), str(runs / name / f"seed{seed}")))
    return first, second


def run_all(schedule: Schedule, runs: Path, jobs: int, echo=print) -> float:
    """Train everything the report needs; returns the wall time in seconds."""
    t0 = time.perf_counter()
    first, second = plan(schedule, runs)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for stage in (first, second):
            for out, wall in pool.map(_job, stage):
                echo(f"  {'found' if wall == 0 else 'trained'} {out}"
                     + (f" in {wall:.0f} s" if wall else ""))
    return time.perf_counter() - t0


# ---- analysis -----------------------------------------------------------------------------------

def _train_seconds(runs: Path, seeds: int) -> dict[str, list[float]]:
    """Wall time each run spent training (from its checkpoint), per experiment."""
    names = list(CAQ_EXPERIMENTS) + ["seesaw_ktl"]
    return {n: [float(read_checkpoint(runs / n / f"seed{s}" / "checkpoint.npz")[0].get("train_s", 0.0))
                for s in range(seeds)] for n in names}


def _logs(runs: Path, name: str, seeds: int) -> list[dict]:
    return [read_log(runs / name / f"seed{s}" / "log.csv") for s in range(seeds)]


def _stack(logs: list[dict], key: str) -> np.ndarray:
    n = min(len(log[key]) for log in logs)
    return np.stack([log[key][:n] for log in logs])


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(y) < window:
        return y
    kernel = np.ones(window) / window
    head = np.cumsum(y[:window - 1]) / np.arange(1, window)
    return np.concatenate([head, np.convolve(y, kernel, mode="valid")])


def first_episode_reaching(values: np.ndarray, limit: float) -> int | None:
    """1-based episode whose value (steps, distance) first reached `limit`, None if never."""
    hits = np.nonzero(values >= limit)[0]
    return int(hits[0]) + 1 if hits.size else None


def first_episode_reliably(values: np.ndarray, limit: float, window: int) -> int | None:
    """1-based episode from which `window` episodes reach `limit` in 9 cases out of 10: learned,
    not a lucky exploration."""
    hit = (values >= limit).astype(float)
    if len(hit) < window:
        return None
    share = np.convolve(hit, np.ones(window) / window, mode="valid")
    ok = np.nonzero(share >= 0.9)[0]
    return int(ok[0]) + 1 if ok.size else None


def _plot_curves(ax, curves: dict[str, np.ndarray], window: int, ylabel: str):
    for label, runs in curves.items():
        x = np.arange(1, runs.shape[1] + 1)
        smooth = np.stack([_smooth(r, window) for r in runs])
        mean = smooth.mean(axis=0)
        ax.plot(x, mean, label=f"{label} (mean of {runs.shape[0]} seeds)")
        ax.fill_between(x, smooth.min(axis=0), smooth.max(axis=0), alpha=0.2)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()


def _figure(path: Path, title: str, curves: dict, window: int, ylabel: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.5))
    _plot_curves(ax, curves, window, ylabel)
    ax.set_title(title + (f" (moving average over {window} episodes)" if window > 1 else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _eval_figure(path: Path, runs: Path, names: dict[str, str], seeds: int) -> None:
    """The greedy evaluations of eval.csv (every 25 episodes): each seed's steps, and the share
    of the last 100 episodes' evaluations that walk the whole episode."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from bipedq.learners.trainer import read_eval_log
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True)
    for ax, (name, label) in zip(np.atleast_1d(axes), names.items()):
        for s in range(seeds):
            ev = read_eval_log(runs / name / f"seed{s}" / "eval.csv")
            if len(ev["episode"]):
                ax.plot(ev["episode"], ev["steps"], ".", alpha=0.6, label=f"seed {s}")
        ax.set_ylabel(f"{label}\nsteps")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("episode")
    fig.suptitle("Greedy policy evaluated every 25 episodes (eval.csv); table.bin is the best")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fmt(values) -> str:
    values = [v for v in values]
    if any(v is None for v in values):
        reached = [v for v in values if v is not None]
        return f"{len(reached)}/{len(values)} seeds" + (f" (at {', '.join(map(str, reached))})" if reached else "")
    return f"{int(np.median(values))} (seeds: {', '.join(map(str, values))})"


def _status(all_met: bool, some_met: bool):
    """A target's verdict: True (met), "partly" (met in part, the row says which part) or False."""
    return True if all_met else ("partly" if some_met else False)


def _greedy_eval(runs: Path, name: str, seeds: int, terrain: str) -> list:
    from bipedq.evaluate import evaluate_table, load_table
    return [evaluate_table(load_table(runs / name / f"seed{s}"), terrain, seed=0) for s in range(seeds)]


LAST_POLICY_EPISODES = 10


def _last_policy_steps(runs: Path, name: str, seed: int, terrain: str) -> tuple[float, float]:
    """Mean steps of a run's last learner (its checkpoint, not table.bin), frozen, over
    LAST_POLICY_EPISODES fresh episodes: (greedy as the firmware runs it, exploring as in
    training at the run's last epsilon with CAQ's sampled bias). Separates what the policy
    knows from what its exploration costs."""
    from bipedq.learners import common, trainer
    meta, arrays = trainer.read_checkpoint(runs / name / f"seed{seed}" / "checkpoint.npz")
    cfg = trainer.RunConfig(**meta["config"])
    learner = trainer.make_learner(cfg)
    learner.load_arrays(arrays)
    env, after = common.make_env(terrain, cfg.reward_lambda), int(meta["episodes_done"])
    episodes = range(after, after + LAST_POLICY_EPISODES)
    greedy = [common.evaluate_greedy(env, learner, e, seed, cfg.steps_per_episode).steps for e in episodes]
    trained = [common.run_episode(env, learner, e, seed, cfg.steps_per_episode, learn=False).steps
               for e in episodes]
    return float(np.mean(greedy)), float(np.mean(trained))


def fixed_switches(runs: Path, seed: int) -> list[tuple[int, ...]]:
    """Every fixed stage -> experience assignment (3^3 of them) over one seed's flat, uphill and
    downhill CAQ tables, each walked on the seesaw as the firmware would: those that cross the
    board. What a KTL table over these experiences can do, whatever KTL learns."""
    import itertools

    from bipedq.learners import common
    from bipedq.learners.ktl import load_experience
    exps = [load_experience(runs / f"{e}_caq" / f"seed{seed}") for e in ("flat", "uphill", "downhill")]
    env = common.make_env("seesaw")
    crossing = []
    for assign in itertools.product(range(len(exps)), repeat=len(exps)):
        obs, info = env.reset(seed=0)
        for _ in range(common.EPISODE_STEPS["seesaw"]):
            e = exps[assign[int(obs["stage"])]]
            obs, _, ended, _, info = env.step(e.env_action(int(obs["phase"]), int(obs["state"])))
            if ended:
                break
        if info["crossed"]:
            crossing.append(assign)
    return crossing


def write_report(schedule: Schedule, runs: Path, doc: Path, figures: Path, wall_s: float | None,
                 command: str) -> dict:
    """Draw the figures and write the markdown; returns the headline numbers."""
    figures.mkdir(parents=True, exist_ok=True)
    seeds = schedule.seeds
    window = max(5, schedule.flat_episodes // 25)
    logs = {name: _logs(runs, name, seeds) for name in
            list(CAQ_EXPERIMENTS) + ["seesaw_ktl", "seesaw_only_flat", "seesaw_only_uphill", "seesaw_only_downhill"]}
    st = {n: _stack(l, "steps") for n, l in logs.items()}
    dist = {n: _stack(l, "distance_m") for n, l in logs.items()}
    figs = {
        "fig14_flat_steps.png": ("Fig. 14: steps per episode on flat ground",
                                 {"CAQ": st["flat_caq"], "DAQ": st["flat_daq"]}, window, "steps (gait phases)"),
        "fig15_flat_distance.png": ("Fig. 15: distance per episode on flat ground",
                                    {"CAQ": dist["flat_caq"], "DAQ": dist["flat_daq"]}, window, "distance (m)"),
        "fig16_uphill_steps.png": ("Fig. 16: CAQ uphill", {"CAQ uphill": st["uphill_caq"]}, window, "steps"),
        "fig17_downhill_steps.png": ("Fig. 17: CAQ downhill", {"CAQ downhill": st["downhill_caq"]}, window, "steps"),
        "fig18_seesaw_ktl.png": ("Fig. 18: KTL on the seesaw", {"KTL": dist["seesaw_ktl"]}, 1, "distance (m)"),
        "fig19_seesaw_experiences.png": (
            "Fig. 19: the seesaw with KTL vs each experience alone",
            {"KTL": dist["seesaw_ktl"], "flat only": dist["seesaw_only_flat"],
             "uphill only": dist["seesaw_only_uphill"], "downhill only": dist["seesaw_only_downhill"]},
            1, "distance (m)"),
    }
    for fname, (title, curves, w, ylabel) in figs.items():
        _figure(figures / fname, title, curves, w, ylabel)
    _eval_figure(figures / "greedy_evaluations.png", runs,
                 {"flat_caq": "CAQ flat", "flat_daq": "DAQ flat", "uphill_caq": "CAQ uphill",
                  "downhill_caq": "CAQ downhill"}, seeds)

    last5_caq = dist["flat_caq"][:, -5:]
    last5_daq = dist["flat_daq"][:, -5:]
    gain = last5_caq.mean() / last5_daq.mean() - 1 if last5_daq.mean() > 0 else float("nan")
    full = {n: [first_episode_reaching(s, 300 if n.startswith("flat") else 100) for s in st[n]]
            for n in st if not n.startswith("seesaw")}
    from sim2d.terrain import SEESAW_FINISH_M as finish_m
    # a seesaw episode crossed when it ended at the far end, not fallen (the env's `crossed`)
    crossed = {n: ((dist[n] >= finish_m) & (_stack(logs[n], "fallen") == 0)).astype(float)
               for n in dist if n.startswith("seesaw")}
    full.update({n: [first_episode_reaching(c, 1.0) for c in crossed[n]] for n in crossed})
    greedy = {n: _greedy_eval(runs, n, seeds, t) for n, (_, t) in CAQ_EXPERIMENTS.items()}
    greedy["seesaw_ktl"] = _greedy_eval(runs, "seesaw_ktl", seeds, "seesaw")
    for e in ("flat", "uphill", "downhill"):
        greedy[f"seesaw_only_{e}"] = _greedy_eval(runs, f"seesaw_only_{e}", seeds, "seesaw")

    rel = os.path.relpath(figures, doc.parent)
    n_eps = dist["flat_caq"].shape[1]
    lines = [
        "# Replication report",
        "",
        f"Written by `{command}` ({schedule.name} schedule: {schedule.flat_episodes} episodes on flat, "
        f"{schedule.slope_episodes} on each slope, {schedule.seesaw_episodes} on the seesaw; "
        f"{seeds} seeds, exploration T = {schedule.decay_T:g}"
        + (f"; this invocation took {wall_s / 60:.1f} min of wall time, reusing runs it found" if wall_s else "")
        + ").",
        f"Training time per run, one process each ({os.cpu_count()} cores shared): "
        + ", ".join(f"{name} {np.mean(t):.0f} s" for name, t in _train_seconds(runs, seeds).items()) + ".",
        "Paper: Lin et al., IEEE Access 4 (2016); its numbers come from Webots, ours from sim2d.",
        "Curves show the mean over seeds; the band spans the seeds' min..max.",
        "",
        "## Table 2: distance over the last five episodes (flat)",
        "",
        "| episode | CAQ (m), mean ± sd over seeds | DAQ (m), mean ± sd | paper CAQ | paper DAQ |",
        "|---|---|---|---|---|",
    ]
    paper = [(3.1309, 2.5724), (3.2305, 2.5996), (3.2682, 2.5727), (3.1559, 2.5725), (3.2442, 2.5728)]
    for i in range(5):
        c, d = last5_caq[:, i], last5_daq[:, i]
        lines.append(f"| {n_eps - 4 + i} | {c.mean():.3f} ± {c.std():.3f} | {d.mean():.3f} ± {d.std():.3f} "
                     f"| {paper[i][0]:.4f} | {paper[i][1]:.4f} |")
    lines += [
        "",
        f"CAQ walks **{100 * gain:+.0f}%** as far as DAQ over the last five episodes (paper: +24%; target ≥ +20%).",
        "",
        "## Headline results",
        "",
        "| result | ours | paper |",
        "|---|---|---|",
        f"| first full 300-step flat episode, CAQ | {_fmt(full['flat_caq'])} | (fewer episodes than DAQ) |",
        f"| first full 300-step flat episode, DAQ | {_fmt(full['flat_daq'])} | |",
        f"| first 100-step uphill episode (CAQ) | {_fmt(full['uphill_caq'])} | 2100 |",
        f"| first 100-step downhill episode (CAQ) | {_fmt(full['downhill_caq'])} | 2105 |",
        f"| first seesaw episode walked off the board's far end ({finish_m:.2f} m), KTL "
        f"| {_fmt(full['seesaw_ktl'])} | within 100 |",
    ]
    for e in ("flat", "uphill", "downhill"):
        lines.append(f"| ... {e} experience alone | {_fmt(full[f'seesaw_only_{e}'])} | never |")
    switches = [fixed_switches(runs, s) for s in range(seeds)]
    names = ("flat", "uphill", "downhill")
    lines.append("| fixed stage -> experience switches that cross the board, of 27 (rising, level, falling) | "
                 + "; ".join(f"seed {k}: {len(c)} (" + (", ".join("/".join(names[i] for i in a) for a in c)
                                                        or "none") + ")"
                             for k, c in enumerate(switches)) + " | |")
    tenth = max(1, n_eps // 10)
    tail_gain = dist["flat_caq"][:, -tenth:].mean() / max(dist["flat_daq"][:, -tenth:].mean(), 1e-9) - 1

    def median_or_never(values):
        reached = [v for v in values if v is not None]
        return np.median(reached) if len(reached) == len(values) else float("inf")

    reliable_window = max(5, min(50, n_eps // 20))
    steady = {n: [first_episode_reliably(s, 300 if n.startswith("flat") else 100, reliable_window)
                  for s in st[n]] for n in st if not n.startswith("seesaw")}
    ktl_window = max(5, dist["seesaw_ktl"].shape[1] // 10)
    steady.update({n: [first_episode_reliably(c, 1.0, ktl_window) for c in crossed[n]] for n in crossed})
    greedy_finish = {n: [r.crossed for r in greedy[n]] for n in greedy if n.startswith("seesaw")}
    # Per seed: KTL's table crosses, and none of that seed's experiences crosses alone (in
    # training or greedily), so the crossing is the switching's doing.
    single_crosses = [any(full[f"seesaw_only_{e}"][k] is not None or greedy_finish[f"seesaw_only_{e}"][k]
                          for e in ("flat", "uphill", "downhill")) for k in range(seeds)]
    ktl_met = [greedy_finish["seesaw_ktl"][k] and steady["seesaw_ktl"][k] is not None
               and not single_crosses[k] for k in range(seeds)]
    verdicts = [
        ("CAQ walks >= 20% farther than DAQ over the last five episodes",
         gain >= 0.20, f"{100 * gain:+.0f}% (over the last tenth of the run: {100 * tail_gain:+.0f}%)"),
        ("CAQ reaches full-length flat episodes (steadily) in fewer episodes than DAQ",
         median_or_never(steady["flat_caq"]) < median_or_never(steady["flat_daq"]),
         f"steadily from: CAQ {_fmt(steady['flat_caq'])}, DAQ {_fmt(steady['flat_daq'])}"),
        ("uphill and downhill reach 100-step episodes",
         _status(all(v is not None for v in steady["uphill_caq"] + steady["downhill_caq"]),
                 all(v is not None for v in full["uphill_caq"] + full["downhill_caq"])
                 and all(r.steps == 100 for n in ("uphill_caq", "downhill_caq") for r in greedy[n])),
         f"first from: uphill {_fmt(full['uphill_caq'])}, downhill {_fmt(full['downhill_caq'])}; "
         f"final tables walking 100: {sum(r.steps == 100 for r in greedy['uphill_caq'] + greedy['downhill_caq'])}"
         f"/{2 * seeds}; steadily from: uphill {_fmt(steady['uphill_caq'])}, downhill {_fmt(steady['downhill_caq'])}"),
        ("KTL walks the seesaw within 100 episodes, no single experience finishes it",
         _status(all(ktl_met), any(ktl_met)),
         f"KTL's final table crosses on {sum(greedy_finish['seesaw_ktl'])}/{seeds} seeds (steadily from "
         f"{_fmt(steady['seesaw_ktl'])}); a single experience also crosses on "
         f"{sum(single_crosses)}/{seeds} seeds; met on {sum(ktl_met)}/{seeds} seeds"),
    ]
    lines += ["", "## Targets (issue 5)", "", "| target | met | ours |", "|---|---|---|"]
    lines += [f"| {t} | {ok if isinstance(ok, str) else ('yes' if ok else '**no**')} | {how} |"
              for t, ok, how in verdicts]
    lines += [""]
    if any(isinstance(ok, str) for _, ok, _ in verdicts):
        lines.append("'Partly' means met in part: for the slopes, training episodes reach 100 steps and "
                     "every final table walks 100 but the training episodes do not stay there; for KTL, "
                     "some seeds, not all.")
    lines += [
        f"'Steadily from' is the first episode after which 9 in 10 of the next {reliable_window} "
        f"({ktl_window} on the seesaw) reach the limit; a single early episode at the limit is "
        "exploration's luck, not learning (the next table shows whether episodes grow).",
        "",
        "## Does learning improve the walk?",
        "",
        "Mean steps per episode over the first and the last tenth of each run (mean over seeds).",
        "",
        "| run | first tenth | last tenth | change |",
        "|---|---|---|---|",
    ]
    for n, steps in st.items():
        tenth = max(1, steps.shape[1] // 10)
        a, b = steps[:, :tenth].mean(), steps[:, -tenth:].mean()
        lines.append(f"| {n} | {a:.1f} | {b:.1f} | {100 * (b / a - 1):+.0f}% |")
    lines += [
        "",
        "## The final tables, greedy (as the firmware runs them: `bipedq evaluate`)",
        "",
        "| run | terrain | distance (m) per seed | steps per seed | falls |",
        "|---|---|---|---|---|",
    ]
    for n, results in greedy.items():
        terrain = CAQ_EXPERIMENTS[n][1] if n in CAQ_EXPERIMENTS else "seesaw"
        lines.append(f"| {n} | {terrain} | {', '.join(f'{r.distance_m:.2f}' for r in results)} | "
                     f"{', '.join(str(r.steps) for r in results)} | {sum(r.fallen for r in results)}/{len(results)} |")
    lines += [
        "",
        "## The last policy of each run, frozen",
        "",
        f"Mean steps over {LAST_POLICY_EPISODES} fresh episodes of the learner as the run left it "
        "(its checkpoint, not the best table above): greedy as the firmware runs it (CAQ: B = Bm), "
        "and exploring as in training (the last epsilon; CAQ: B sampled around Bm).",
        "",
        "| run | greedy, per seed | exploring, per seed |",
        "|---|---|---|",
    ]
    for n, (_, terrain) in CAQ_EXPERIMENTS.items():
        last = [_last_policy_steps(runs, n, s, terrain) for s in range(seeds)]
        lines.append(f"| {n} | {', '.join(f'{g:.0f}' for g, _ in last)} | "
                     f"{', '.join(f'{t:.0f}' for _, t in last)} |")
    lines += ["", "## Figures", ""]
    for fname, (title, *_rest) in figs.items():
        lines += [f"### {title}", "", f"![{title}]({rel}/{fname})", ""]
    lines += ["### The greedy policy during training", "",
              "With alpha = 0.9 one fall rewrites a Q entry the walk passes every gait cycle, so the "
              "greedy policy jumps between walking the whole episode and falling within a cycle; the "
              "trainer keeps the best evaluation as table.bin.", "",
              f"![greedy evaluations]({rel}/greedy_evaluations.png)", ""]
    lines += ["## Where we differ from the paper", ""] + DIFFERENCES + [""]
    doc.write_text("\n".join(lines))
    return {"caq_vs_daq": gain, "full": full, "verdicts": verdicts}


DIFFERENCES = [
    "- Simulator: sim2d is two coupled planar pymunk models (sagittal and lateral), not Webots' 3-D "
    "model; absolute distances and step counts are not comparable, only the shape of the curves.",
    "- One learning step is one gait phase (10-20 control cycles of 10 ms); an episode is up to 300 "
    "phases on flat and 100 on slopes and the seesaw, as the paper's step limits.",
    "- T, beta_v, the bias limits and lambda are not given by the paper; ours and their reasons are in "
    "docs/learners.md. Eq. 6's step beta_m*|dQ| is capped at 1 (as printed, a fall would throw Bm far "
    "past the sampled bias); B (hence Bm) is clipped to +-300 cdeg and Bv to [0.01, 4] deg^2.",
    "- lambda = 0.1: falling must stay worse than any walk. Walking on forever with the ZMP d cm off "
    "is worth -lambda*d/(1-gamma) against -10 for a fall, and d reaches 6 cm on this sole; at the "
    "paper's upper values a walk near the sole's edge would be worth less than falling at once.",
    "- Q starts at -10 (a fall), and ties between equal Q values are broken at random while "
    "learning: 0 made the greedy policy keep trying untried entries, and lowest-index ties handed "
    "an untrained learner E_short, which walks on flat ground (docs/learners.md).",
    "- table.bin is the best of the greedy evaluations the trainer runs every 25 episodes "
    "(eval.csv), not the last policy: with alpha = 0.9 one fall rewrites a Q entry the walk "
    "passes every gait cycle. The section 'The final tables' shows these.",
    "- sim2d's soles are 4 mm rockers and its bodies are damped (30% of velocity kept per second), "
    "standing in for rubber soles and servo friction; without the damping a wrong action made the "
    "robot fall up to 160 phases later and nothing could be learned (docs/sim2d.md, Learnability).",
    "- The seesaw board rests at 2.5 deg, the slopes' angle, so its halves are the uphill and "
    "downhill the experiences learned; at 5 deg no switch between them crossed it (docs/learners.md).",
    "- KTL's c of Eq. 10 is our reading: the number of grid cells the ZMP moved between s_t and s_t+1.",
    "- 'Finishing' the seesaw is an episode whose distance reaches the board's far end "
    "(sim2d.terrain.SEESAW_FINISH_M from the robot's start on the near half). The seesaw episode "
    "ends there, crossed, not fallen: stepping 2 cm down off the board made every crossing a fall, "
    "so Eq. 10 gave crossing the board the same -10 as falling on it, and KTL learned to stop short.",
    "- The paper shows one run per curve; we show the mean and spread of several seeds.",
]
