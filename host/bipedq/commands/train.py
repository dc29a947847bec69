"""`bipedq train`: learn a walking policy in sim2d or sim3d (DAQ, CAQ, or KTL on the seesaw), or
on the robot itself (--port URL, --hil native|qemu: bipedq.robot_train)."""
from __future__ import annotations

import sys


def register(sub) -> None:
    from bipedq.commands import TERRAINS, add_command
    p = add_command(
        sub, "train", help="train DAQ/CAQ on flat or slopes, or KTL on the seesaw; writes DIR/table.bin",
        description="Train a policy against the simulator (or on the robot: --port, --hil). DIR gets "
        "log.csv (one row per episode), eval.csv, checkpoint.npz (resumable) and, at the end, "
        "table.bin (for bipedq upload).",
        examples=["bipedq train --config configs/flat_caq_family.toml --out runs/flat   # over a family of builds",
                  "bipedq train --algo caq --terrain flat --episodes 2500 --seed 0 --out runs/flat_caq",
                  "bipedq train --config flat_caq_two_sims --out runs/flat_two   # sim2d and sim3d, pushed",
                  "bipedq train --hil native --algo caq --terrain flat --episodes 20 --init runs/flat_caq "
                  "--out runs/flat_caq_hil"])
    p.add_argument("--config", metavar="TOML", help="an experiment file (configs/*.toml); "
                   "options given here override it")
    p.add_argument("--algo", choices=["daq", "caq", "ktl"], help="the learner: daq (discrete-action "
                   "Q-learning), caq (continuous-action: Gaussian biases per action) or ktl (the "
                   "seesaw: chooses among trained CAQ experiences); required unless --config gives it")
    p.add_argument("--terrain", choices=TERRAINS, help="flat, uphill, downhill (daq/caq) or seesaw "
                   "(ktl); required unless --config gives it")
    p.add_argument("--episodes", type=int, help="episodes to train (paper: 2500); required unless --config gives it")
    p.add_argument("--seed", type=int, help="the run's one seed (default: 0)")
    p.add_argument("--experience", action="append", metavar="DIR",
                   help="KTL: a trained CAQ run directory (repeat: flat, uphill, downhill)")
    p.add_argument("--max-steps", type=int, help="steps (gait phases) per episode "
                   "(default: 300 on flat, 100 otherwise)")
    p.add_argument("--reward-lambda", type=float, help="lambda of Eq. 9, in [0, 0.5] (default: 0.1, docs/learners.md)")
    p.add_argument("--eval-every", type=int, metavar="N", help="episodes between greedy "
                   "evaluations (eval.csv; table.bin is the best one; default: 25)")
    p.add_argument("--robots", metavar="FAMILY", help="train over a robot family "
                   "(configs/robots/NAME.toml, or a path): a new robot each episode, and the "
                   "greedy evaluations that choose table.bin judge over several of its robots")
    p.add_argument("--selection-robots", type=int, metavar="N", help="with --robots: robots of "
                   "the family each greedy evaluation walks (default: 50)")
    p.add_argument("--finalists", type=int, metavar="N", help="with --robots: the N best greedy "
                   "evaluations (the untrained policy competes too) walk again at the end on as "
                   "many fresh robots as --selection-robots; the best there becomes table.bin "
                   "(finalists.csv; default: 5)")
    p.add_argument("--sim", metavar="SIM[,SIM]", help="the simulator to train on: sim2d or sim3d, "
                   "the independent MuJoCo robot (docs/sim3d.md), or both, sim2d,sim3d: one learner "
                   "on episodes of each, and the greedy evaluations that choose table.bin walk every "
                   "robot on each (default: sim2d)")
    p.add_argument("--sim3d-share", type=float, metavar="S", help="with --sim sim2d,sim3d: the share "
                   "of the episodes walked on sim3d, in [0, 1] (default: 0.5; episode k is sim3d's "
                   "when floor((k+1)S) > floor(kS): 0.5 alternates)")
    p.add_argument("--disturbances", metavar="SET", help="train under a disturbance set "
                   "(configs/disturbances/NAME.toml, e.g. pushes, or a path): each episode walks a "
                   "draw of it, and the greedy evaluations that choose table.bin its selection "
                   "draws (finalists its confirmation draws)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a learner parameter, e.g. --set decay_T=50 (a vector as a comma list)")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in DIR from its checkpoint")
    p.add_argument("--generation", type=int, metavar="N", help="table.bin's generation "
                   "(default: the export time in seconds, so newer tables supersede older ones)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--init", metavar="DIR", help="start from a trained run (its checkpoint.npz, else its "
                   "table.bin): fine-tuning, e.g. on the robot from the simulator's table")
    p.add_argument("--explore-from", type=int, metavar="E", help="exploration continues from episode E "
                   "(default: the --init run's episodes, else 0)")
    robot = p.add_argument_group("learning on the robot (docs/hardware.md)")
    robot.add_argument("--port", metavar="URL", help="train on the robot on this link (/dev/ttyUSB0, "
                       "socket://...): the firmware walks host-driven, the host learns")
    robot.add_argument("--hil", choices=["native", "qemu"], help="train on the virtual robot through "
                       "the real firmware (a HIL rig); episodes reset through its control channel")
    robot.add_argument("--baud", type=int, default=57600, help="with --port: link baud rate (the BT-210's)")
    robot.add_argument("--reset-command", metavar="CMD", help="with --port: run CMD before each episode "
                       "(exit 0 = the robot stands at its start) instead of asking on the terminal")
    robot.add_argument("--wait-ms", type=int, default=0, metavar="MS", help="how long each phase start "
                       "waits for the host's action before the firmware takes its own (1..255; "
                       "default: 0, the firmware's 20 ms)")
    robot.add_argument("--on-host-lost", choices=["stand", "table"], default="stand",
                       help="when the host stops answering: stand, or walk on with the robot's table")
    robot.add_argument("--upload-init", action="store_true", help="with --port and --init: upload the "
                       "init run's table.bin first, so the firmware's fallback is the policy the host starts from")
    p.set_defaults(func=run)


def _parse_sets(items: list[str]) -> tuple[dict, dict]:
    """--set NAME=VALUE items as (values, where each came from: "--set NAME=VALUE")."""
    from bipedq.errors import UserError
    out, origin = {}, {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UserError(f"--set {item!r}: expected NAME=VALUE, e.g. --set alpha=0.1")
        try:   # a comma list for a vector parameter: --set prior_bias_cdeg=-70,-30,...
            numbers = [float(v) for v in value.split(",")]
        except ValueError:
            raise UserError(f"--set {item!r}: {value!r} is not a number or a comma list of numbers") from None
        out[name.strip()] = numbers if "," in value else numbers[0]
        origin[name.strip()] = f"--set {item}"
    return out, origin


# The RunConfig field each command-line option sets (option name, args attribute, field).
FLAG_FIELDS = (("--algo", "algo", "algo"), ("--terrain", "terrain", "terrain"),
               ("--episodes", "episodes", "episodes"), ("--seed", "seed", "seed"),
               ("--experience", "experience", "experiences"), ("--max-steps", "max_steps", "max_steps"),
               ("--reward-lambda", "reward_lambda", "reward_lambda"),
               ("--eval-every", "eval_every", "eval_every"), ("--robots", "robots", "robots"),
               ("--selection-robots", "selection_robots", "selection_robots"),
               ("--finalists", "finalists", "finalists"), ("--sim", "sim", "sim"),
               ("--sim3d-share", "sim3d_share", "sim3d_share"), ("--disturbances", "disturbances", "disturbances"),
               ("--init", "init", "init"), ("--explore-from", "explore_from", "episode_offset"))


def build_config(args):
    """RunConfig from --config (if any) overridden by the command line, checked in full
    (RunConfig.validate) before anything runs: a problem names the file, flag or --set it came
    from."""
    from pathlib import Path

    from bipedq.errors import UserError
    from bipedq.training import RunConfig, load_config_file, read_checkpoint
    data, origin = {}, {}
    if args.resume:   # the checkpoint's settings are the base; anything given must agree
        ckpt = Path(args.out) / "checkpoint.npz"
        if not ckpt.exists():
            raise UserError(f"--resume: {args.out} holds no checkpoint.npz to resume from")
        data = read_checkpoint(ckpt)[0]["config"]
        data.pop("checkpoint_every", None)
        origin = {k: f"checkpoint {ckpt}" for k in data}
    if args.config:
        from_file = load_config_file(args.config)
        data.update(from_file)
        origin.update({k: f"config {args.config}" for k in from_file})
        origin.update({f"hyper.{k}": f"config {args.config} [hyper]" for k in from_file.get("hyper", {})})
    for flag, attr, key in FLAG_FIELDS:
        value = getattr(args, attr)
        if value is not None:
            data[key], origin[key] = value, flag
    for key in ("algo", "terrain", "episodes"):
        if key not in data:
            raise UserError(f"--{key} is required (or give it in --config)")
    if data.get("init") and not args.resume:   # fine-tuning: the init run's learner, then ours
        from bipedq.robot_train import init_settings
        hyper, episodes = init_settings(data["init"], data["algo"])
        origin.update({f"hyper.{k}": f"--init {data['init']}" for k in hyper if k not in data.get("hyper", {})})
        data["hyper"] = {**hyper, **data.get("hyper", {})}
        if args.explore_from is None:
            data["episode_offset"] = episodes
    sets, set_origin = _parse_sets(args.set)
    data["hyper"] = {**data.get("hyper", {}), **sets}
    origin.update({f"hyper.{k}": v for k, v in set_origin.items()})
    cfg = RunConfig(**data)
    return cfg.validate(lambda name: origin.get(name, "the run's settings"))


def run(args) -> int:
    from bipedq.errors import UserError
    from bipedq import training
    cfg = build_config(args)
    if args.generation is not None and not 0 < args.generation < 2 ** 32:
        raise UserError(f"--generation must be in 1..{2 ** 32 - 1}, not {args.generation}")
    progress = not args.quiet and sys.stderr.isatty()
    if args.port and args.hil:
        raise UserError("give --port (a robot) or --hil (the virtual robot), not both")
    if args.port or args.hil:
        s = _train_on_robot(cfg, args, progress)
    else:
        # without a terminal (a log file, CI), a plain line every 5% of the run instead of a bar
        log_every = None if args.quiet or progress else max(1, cfg.episodes // 20)
        s = training.train(cfg, args.out, resume=args.resume, progress=progress, generation=args.generation,
                           log_every=log_every)
    rate = s.episodes_run / s.wall_s if s.wall_s > 0 else float("inf")
    log = training.read_log(s.out / "log.csv")
    tail = slice(-min(5, len(log["steps"])), None)
    print(f"{cfg.algo} {cfg.terrain} seed {cfg.seed}: {s.episodes_done}/{cfg.episodes} episodes "
          f"({s.episodes_run} in {s.wall_s:.1f} s, {rate:.1f} episodes/s); last 5: "
          f"{log['steps'][tail].mean():.1f} steps, {log['distance_m'][tail].mean():.3f} m, "
          f"{int(log['fallen'][tail].sum())} fell; falls in all {int(log['fallen'].sum())}")
    if s.interrupted:
        print(f"interrupted: checkpoint saved at episode {s.episodes_done}; continue with "
              f"bipedq train --resume --out {args.out}", file=sys.stderr)
        return 130
    print(f"wrote {s.out / 'table.bin'}")
    return 0


def _train_on_robot(cfg, args, progress: bool):
    """--port: the robot on that link (reset by a person or --reset-command); --hil: a HIL rig's
    virtual robot (reset through its control channel), the firmware given the --init table."""
    from bipedq import robot_train
    from bipedq.errors import UserError
    from bipedq.link.client import RobotLink
    if not 0 <= args.wait_ms <= 255:
        raise UserError(f"--wait-ms must be 0..255, not {args.wait_ms}")
    if cfg.robots:
        raise UserError("--robots trains over a simulated family; on a robot (--port, --hil) the robot is the one there")
    if len(cfg.sims) > 1:
        raise UserError(f"--sim {cfg.sim} trains over both simulators; on a robot (--port, --hil) one "
                        "physics walks: give --sim sim2d or --sim sim3d")
    if cfg.disturbances:
        raise UserError("--disturbances draws pushes and ground in a simulator; on a robot (--port, --hil) "
                        "the disturbances are the ones there")
    common = dict(resume=args.resume, progress=progress, wait_ms=args.wait_ms, on_host_lost=args.on_host_lost,
                  generation=args.generation)
    if args.port:
        reset = (robot_train.command_reset(args.reset_command) if args.reset_command
                 else robot_train.person_reset())
        with RobotLink(args.port, baud=args.baud) as link:
            link.hello()
            if args.upload_init and cfg.init:
                robot_train.upload_init_table(link, cfg.init)
            return robot_train.train_on_robot(cfg, args.out, link, reset, robot_id=f"robot:{args.port}", **common)
    from bipedq.hil import HilRig
    with HilRig(args.hil, terrain=cfg.terrain, seed=cfg.seed, period_ms=2 if args.hil == "native" else None,
                sim=cfg.sim) as rig, rig.link() as link:
        link.hello()
        if cfg.init:
            robot_train.upload_init_table(link, cfg.init)
        return robot_train.train_on_robot(cfg, args.out, link, robot_train.rig_reset(rig, link),
                                          distance_m=rig.robot.distance_after, robot_id=f"hil:{args.hil}",
                                          **common)
