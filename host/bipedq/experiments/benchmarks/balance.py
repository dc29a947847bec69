"""Balance speed: the two-physics training run (configs/flat_caq_two_sims.toml: both simulators,
pushed), its 2500 episodes whole (target <= 10 min; --quick: its first 50, whose evaluations are
not yet cut short, so slower per episode than the run), and judging one table on held-out robots
of each simulator beside its ablation and the open-loop rivals (target <= 60 s for 200 each),
with the rivals searched and then kept (--baselines)."""
from __future__ import annotations

import contextlib
import io
import tempfile
import time
from pathlib import Path

PAPER_EPISODES = 2500


def _train_two_sims(out: Path, episodes: int) -> float:
    """Wall seconds of `episodes` of the flat two-physics configuration, evaluations included."""
    from bipedq.training import RunConfig, load_config_file, train
    data = load_config_file("flat_caq_two_sims")
    data.update(episodes=episodes)
    data["hyper"] = {**data.get("hyper", {}), "decay_T": 300.0 * episodes / PAPER_EPISODES}
    t0 = time.perf_counter()
    train(RunConfig(**data), out, progress=False, generation=1)
    return time.perf_counter() - t0


def _evaluate(run: Path, count: int, baselines: Path) -> float:
    """Wall seconds of `bipedq evaluate RUN --robots bioloid --count N --sim sim2d,sim3d`."""
    from bipedq import cli
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(["evaluate", str(run), "--robots", "bioloid", "--count", str(count),
                           "--sim", "sim2d,sim3d", "--baselines", str(baselines), "--jobs", "1"])
    if status:
        raise RuntimeError(f"bipedq evaluate exited {status}")
    return time.perf_counter() - t0


def run(args) -> int:
    quick = getattr(args, "quick", False)
    episodes, count = (50, 20) if quick else (PAPER_EPISODES, 200)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "flat_caq_two_sims"
        wall = _train_two_sims(out, episodes)
        print(f"two-physics flat training (flat_caq_two_sims, pushed), {episodes} episodes: "
              f"{wall / 60:.1f} min, {episodes / wall:.1f} episodes/s"
              + (" (the first episodes only: --quick)" if quick else " (target <= 10 min)"))
        first = _evaluate(out, count, Path(tmp) / "baselines")
        kept = _evaluate(out, count, Path(tmp) / "baselines")
        print(f"judging one table on {count} held-out robots per simulator (sim2d, sim3d) beside its "
              f"ablation and three open-loop rivals: {first:.0f} s with the rivals searched, "
              f"{kept:.0f} s with them kept (--baselines; target <= 60 s for 200)")
    return 0
