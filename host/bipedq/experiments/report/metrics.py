"""The report's numbers and verdicts: pure functions of the runs' logs and walks (a RunData),
no simulator, no files. compute() returns them all as a Results."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bipedq_core.task import crossing_task

from .runs import TABLE_RUNS, RunData

FLAT_LIMIT, SLOPE_LIMIT = 300, 100     # a full episode: phases on flat / on a slope
PAPER_TABLE2 = [(3.1309, 2.5724), (3.2305, 2.5996), (3.2682, 2.5727), (3.1559, 2.5725), (3.2442, 2.5728)]


def stack(logs: list[dict], key: str) -> np.ndarray:
    """One log column of every seed as rows, cut to the shortest run."""
    n = min(len(log[key]) for log in logs)
    return np.stack([log[key][:n] for log in logs])


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Moving average over `window` (a growing window over the first window - 1 values)."""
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
    hit = (values >= limit).astype(int)
    if len(hit) < window:
        return None
    # counted in integers: a float share of 9 in 10 sums to 0.8999... and would need 10 in 10
    need = -(-9 * window // 10)
    ok = np.nonzero(np.convolve(hit, np.ones(window, dtype=int), mode="valid") >= need)[0]
    return int(ok[0]) + 1 if ok.size else None


def status(all_met: bool, some_met: bool):
    """A target's verdict: True (met), "partly" (met in part, the row says which part) or False."""
    return True if all_met else ("partly" if some_met else False)


def median_or_never(values) -> float:
    reached = [v for v in values if v is not None]
    return float(np.median(reached)) if len(reached) == len(values) else float("inf")


def fmt_episodes(values) -> str:
    """First episodes per seed: the median and each seed's, or how many seeds reached it."""
    values = list(values)
    if any(v is None for v in values):
        reached = [v for v in values if v is not None]
        return f"{len(reached)}/{len(values)} seeds" + (f" (at {', '.join(map(str, reached))})" if reached else "")
    return f"{int(np.median(values))} (seeds: {', '.join(map(str, values))})"


# ---- robustness -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Comparison:
    """A table beside the constant gait on the same robots."""
    table_full: int
    baseline_full: int
    count: int
    table_mean_m: float
    baseline_mean_m: float

    @property
    def more_full(self) -> bool:
        """At least as many robots walking the full episode (or crossing)."""
        return self.table_full >= self.baseline_full

    @property
    def farther(self) -> bool:
        return self.table_mean_m > self.baseline_mean_m

    @property
    def beats(self) -> bool:
        """bipedq.robustness.beats: as many robots walking the full episode (or crossing), and
        farther on average."""
        from bipedq.robustness import beats
        return beats(self.table_full, self.baseline_full, self.table_mean_m, self.baseline_mean_m)


def compare(table, baseline) -> Comparison:
    """Comparison of two bipedq.robustness.Walks over the same robots."""
    if table.count != baseline.count:
        raise ValueError(f"the table walked {table.count} robots, the baseline {baseline.count}")
    mean = lambda w: w.distance_summary().get("mean", 0.0)    # noqa: E731
    return Comparison(table.full, baseline.full, table.count, mean(table), mean(baseline))


@dataclass(frozen=True)
class RobustnessVerdict:
    experiment: str
    met: object            # True, "partly" or False (as the targets)
    text: str


def robustness_verdict(experiment: str, comparisons: list[Comparison]) -> RobustnessVerdict:
    """Does the experiment's table beat the constant gait on the held-out robots? Yes when it
    does on every seed, partly on some, no on none; the text says on which and by how much."""
    won = [c.beats for c in comparisons]
    n = len(comparisons)
    per_seed = "; ".join(
        f"seed {k}: {c.table_full} vs {c.baseline_full} of {c.count} full, "
        f"{c.table_mean_m:.2f} vs {c.baseline_mean_m:.2f} m"
        + ("" if c.beats else " (" + ", ".join(
            w for w, bad in (("fewer robots full", not c.more_full), ("not farther", not c.farther)) if bad) + ")")
        for k, c in enumerate(comparisons))
    met = status(n > 0 and all(won), any(won))
    word = {True: "yes", "partly": "partly", False: "no"}[met]
    return RobustnessVerdict(experiment, met, f"{word}: the table beats the constant gait on "
                             f"{sum(won)}/{n} seeds ({per_seed})")


@dataclass
class SweepRow:
    """One range of the family at its two ends: phases walked by each seed's table and by the
    constant gait (the same action for every seed of a terrain), and whether each crossed
    (the seesaw)."""
    path: str
    low: object
    high: object
    table_low: list[int]
    table_high: list[int]
    baseline_low: int
    baseline_high: int
    table_low_crossed: list[bool] = field(default_factory=list)
    table_high_crossed: list[bool] = field(default_factory=list)
    baseline_low_crossed: bool = False
    baseline_high_crossed: bool = False


def sweep_rows(sweeps: list[list]) -> list[SweepRow]:
    """Per-seed one_at_a_time() rows (bipedq.robustness.OneAtATime) -> one SweepRow per range."""
    rows: dict[str, SweepRow] = {}
    for per_seed in sweeps:
        for r in per_seed:
            row = rows.setdefault(r.path, SweepRow(r.path, None, None, [], [], 0, 0))
            if r.end == "low":
                row.low, row.baseline_low, row.baseline_low_crossed = r.value, r.baseline_steps, r.baseline_crossed
                row.table_low.append(r.table_steps)
                row.table_low_crossed.append(r.table_crossed)
            else:
                row.high, row.baseline_high, row.baseline_high_crossed = r.value, r.baseline_steps, r.baseline_crossed
                row.table_high.append(r.table_steps)
                row.table_high_crossed.append(r.table_crossed)
    return list(rows.values())


def sweep_full(rows: list[SweepRow], max_steps: int, seeds: int, crossing: bool = False) -> tuple[list[int], int]:
    """(per seed: range ends at which the table did the task, the same for the constant gait):
    walked max_steps phases, or with `crossing` (the seesaw) crossed the board, which ends the
    episode before max_steps."""
    if crossing:
        table = [sum(r.table_low_crossed[k] + r.table_high_crossed[k] for r in rows) for k in range(seeds)]
        return table, sum(r.baseline_low_crossed + r.baseline_high_crossed for r in rows)
    table = [sum((r.table_low[k] >= max_steps) + (r.table_high[k] >= max_steps) for r in rows)
             for k in range(seeds)]
    base = sum((r.baseline_low >= max_steps) + (r.baseline_high >= max_steps) for r in rows)
    return table, base


@dataclass
class RobustnessResults:
    family: str
    count: int
    seed: int
    trained_over: str | None
    runs: dict[str, list]                         # experiment -> per seed runs.TableRobustness
    comparisons: dict[str, list[Comparison]]
    verdicts: dict[str, RobustnessVerdict]
    family_comparisons: dict[str, list[Comparison]]   # against the family's best constant gait
    family_verdicts: dict[str, RobustnessVerdict]
    sweeps: dict[str, list[SweepRow]]
    sweep_full: dict[str, tuple[list[int], int]]
    max_steps: dict[str, int]


def robustness_results(data: RunData) -> RobustnessResults | None:
    if not data.robustness or not all(data.robustness.get(n) for n in TABLE_RUNS):
        return None
    comps = {n: [compare(r.held.table, r.held.baseline) for r in rs] for n, rs in data.robustness.items()}
    family = {n: [compare(r.held.table, r.held.family_baseline) for r in rs] for n, rs in data.robustness.items()}
    sweeps = {n: sweep_rows([r.sweep for r in rs]) for n, rs in data.robustness.items()}
    max_steps = {n: rs[0].held.table.max_steps for n, rs in data.robustness.items()}
    first = data.robustness["flat_caq"][0].held
    return RobustnessResults(
        first.family, first.table.count, first.seed, data.schedule.robots, data.robustness, comps,
        {n: robustness_verdict(n, c) for n, c in comps.items()},
        family, {n: robustness_verdict(n, c) for n, c in family.items()}, sweeps,
        {n: sweep_full(rows, max_steps[n], len(data.robustness[n]), crossing_task(TABLE_RUNS[n]))
         for n, rows in sweeps.items()},
        max_steps)


# ---- the paper's results --------------------------------------------------------------------------

@dataclass
class Results:
    steps: dict[str, np.ndarray]            # run -> seeds x episodes
    distance: dict[str, np.ndarray]
    crossed: dict[str, np.ndarray]          # seesaw runs -> seeds x episodes, 1.0 where crossed
    window: int                             # the curves' moving average
    last5_caq: np.ndarray
    last5_daq: np.ndarray
    gain: float                             # CAQ's last-5 distance over DAQ's, - 1
    tail_gain: float                        # the same over the last tenth of the run
    full: dict[str, list]                   # run -> per seed first full / crossing episode
    steady: dict[str, list]                 # run -> per seed first episode reached reliably
    reliable_window: int
    ktl_window: int
    greedy_finish: dict[str, list[bool]]    # seesaw run -> per seed: its table crosses
    single_crosses: list[bool]              # per seed: a single experience crosses alone
    ktl_met: list[bool]
    verdicts: list[tuple[str, object, str]]    # (target, met, how)
    improvement: dict[str, tuple[float, float]]   # run -> mean steps (first tenth, last tenth)
    robustness: RobustnessResults | None = None


def compute(data: RunData) -> Results:
    seeds = data.seeds
    window = max(5, data.schedule.flat_episodes // 25)
    st = {n: stack(l, "steps") for n, l in data.logs.items()}
    dist = {n: stack(l, "distance_m") for n, l in data.logs.items()}
    # a seesaw episode crossed when it ended at the far end, not fallen (log.csv's `crossed`)
    crossed = {n: stack(l, "crossed") for n, l in data.logs.items() if n.startswith("seesaw")}
    last5_caq, last5_daq = dist["flat_caq"][:, -5:], dist["flat_daq"][:, -5:]
    gain = last5_caq.mean() / last5_daq.mean() - 1 if last5_daq.mean() > 0 else float("nan")
    full = {n: [first_episode_reaching(s, FLAT_LIMIT if n.startswith("flat") else SLOPE_LIMIT) for s in st[n]]
            for n in st if not n.startswith("seesaw")}
    full.update({n: [first_episode_reaching(c, 1.0) for c in crossed[n]] for n in crossed})
    n_eps = dist["flat_caq"].shape[1]
    tenth = max(1, n_eps // 10)
    tail_gain = dist["flat_caq"][:, -tenth:].mean() / max(dist["flat_daq"][:, -tenth:].mean(), 1e-9) - 1
    reliable_window = max(5, min(50, n_eps // 20))
    steady = {n: [first_episode_reliably(s, FLAT_LIMIT if n.startswith("flat") else SLOPE_LIMIT, reliable_window)
                  for s in st[n]] for n in st if not n.startswith("seesaw")}
    ktl_window = max(5, dist["seesaw_ktl"].shape[1] // 10)
    steady.update({n: [first_episode_reliably(c, 1.0, ktl_window) for c in crossed[n]] for n in crossed})
    greedy = data.greedy
    greedy_finish = {n: [bool(r.crossed) for r in greedy[n]] for n in greedy if n.startswith("seesaw")}
    # Per seed: KTL's table crosses, and none of that seed's experiences crosses alone (in
    # training or greedily), so the crossing is the switching's doing.
    single_crosses = [any(full[f"seesaw_only_{e}"][k] is not None or greedy_finish[f"seesaw_only_{e}"][k]
                          for e in ("flat", "uphill", "downhill")) for k in range(seeds)]
    ktl_met = [greedy_finish["seesaw_ktl"][k] and steady["seesaw_ktl"][k] is not None
               and not single_crosses[k] for k in range(seeds)]
    slopes = [r for n in ("uphill_caq", "downhill_caq") for r in greedy[n]]
    verdicts = [
        ("CAQ walks >= 20% farther than DAQ over the last five episodes",
         bool(gain >= 0.20), f"{100 * gain:+.0f}% (over the last tenth of the run: {100 * tail_gain:+.0f}%)"),
        ("CAQ reaches full-length flat episodes (steadily) in fewer episodes than DAQ",
         median_or_never(steady["flat_caq"]) < median_or_never(steady["flat_daq"]),
         f"steadily from: CAQ {fmt_episodes(steady['flat_caq'])}, DAQ {fmt_episodes(steady['flat_daq'])}"),
        ("uphill and downhill reach 100-step episodes",
         status(all(v is not None for v in steady["uphill_caq"] + steady["downhill_caq"]),
                all(v is not None for v in full["uphill_caq"] + full["downhill_caq"])
                and all(r.steps == SLOPE_LIMIT for r in slopes)),
         f"first from: uphill {fmt_episodes(full['uphill_caq'])}, downhill {fmt_episodes(full['downhill_caq'])}; "
         f"final tables walking 100: {sum(r.steps == SLOPE_LIMIT for r in slopes)}"
         f"/{2 * seeds}; steadily from: uphill {fmt_episodes(steady['uphill_caq'])}, "
         f"downhill {fmt_episodes(steady['downhill_caq'])}"),
        ("KTL walks the seesaw within 100 episodes, no single experience finishes it",
         status(all(ktl_met), any(ktl_met)),
         f"KTL's final table crosses on {sum(greedy_finish['seesaw_ktl'])}/{seeds} seeds (steadily from "
         f"{fmt_episodes(steady['seesaw_ktl'])}); a single experience also crosses on "
         f"{sum(single_crosses)}/{seeds} seeds; met on {sum(ktl_met)}/{seeds} seeds"),
    ]
    improvement = {}
    for n, steps in st.items():
        t = max(1, steps.shape[1] // 10)
        improvement[n] = (float(steps[:, :t].mean()), float(steps[:, -t:].mean()))
    return Results(st, dist, crossed, window, last5_caq, last5_daq, gain, tail_gain, full, steady,
                   reliable_window, ktl_window, greedy_finish, single_crosses, ktl_met, verdicts,
                   improvement, robustness_results(data))


__all__ = ["Comparison", "Results", "RobustnessResults", "RobustnessVerdict",
           "SweepRow", "compare", "compute", "first_episode_reaching", "first_episode_reliably",
           "fmt_episodes", "robustness_results", "robustness_verdict", "smooth", "stack", "status",
           "sweep_full", "sweep_rows"]
