"""Hardware in the loop: the real firmware (native process or QEMU image) on a servo bus served
by the virtual robot, driven over its host link exactly as a user drives the real robot.

    host (RobotLink) ── pty ── PtyBridge ── pty ── firmware ── pty (servo bus) ── VirtualRobot
                                                   native: --host --bus --flash     (own process:
                                                   QEMU: USART1, USART2, semihosted  sim2d model)
                                                   flash file

The virtual robot lives in its own process so the Python host side (link, bridge) never steals
its time; the firmware is lock-stepped to it (one SYNC_WRITE = one control period), so a walk is
deterministic and equals `bipedq.evaluate.evaluate_table` of the same table and seed.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import signal
import subprocess
import tempfile
import termios
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bipedq import paths
from bipedq.errors import UserError
from bipedq.bridge import PtyBridge
from bipedq_core import messages as M

FIRMWARES = ("native", "qemu", "cm530-emu")


class HilError(UserError):
    """The rig could not be set up or the firmware stopped (one line, with where the logs are)."""


BOOT_TIMEOUT_S = 20.0
# A loaded 2-core machine can stall the virtual robot's process for tens of ms; the boards'
# 20 ms default would then report a silent foot board that is only late.
HIL_BUS_TIMEOUT_US = 1_000_000
FLASH_FILE_NAME = "bipedq_flash.bin"  # the table area of the emulated flash, in the rig's workdir
RESET_QUIET_S = 0.05  # a virtual robot reset waits this long for bus bytes already sent to land


class Pty:
    """A pty pair in raw mode. The slave stays open here, so the master never reads EIO while
    the program on the slave side is restarting.

    All output flags are cleared, not only OPOST (tty.setraw's choice): QEMU turns OPOST back on
    when it opens a tty, and with ONLCR still set every 0x0A the guest sent would arrive as
    0x0D 0x0A, corrupting one packet in a few."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        attrs = termios.tcgetattr(self.slave)
        attrs[1] = 0  # c_oflag: no output processing of any kind
        termios.tcsetattr(self.slave, termios.TCSANOW, attrs)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


# ---- the virtual robot, in its own process -------------------------------------------------

def robot_model(sim: str, terrain: str, seed: int, robot_params=None):
    """The model the virtual robot serves: None for sim2d's own (VirtualRobot builds it), or
    sim3d's MuJoCo robot of `robot_params` on the terrain, behind the same bus."""
    if sim == "sim2d":
        return None
    from sim2d.robot import NOMINAL
    from sim3d.model import Bioloid3D
    return Bioloid3D(terrain, seed=seed, robot=robot_params or NOMINAL)


def _virtual_robot_main(conn, terrain: str, seed: int, robot_params=None, sim: str = "sim2d") -> None:
    try:
        from sim2d.model import BipedModel
        from sim2d.robot import NOMINAL
        from sim2d.virtual_robot import VirtualRobot

        bus = Pty()
        os.set_blocking(bus.master, True)
        vr = VirtualRobot(bus.master, terrain=terrain, seed=seed, robot=robot_params or NOMINAL,
                          model=robot_model(sim, terrain, seed, robot_params))
        distance_m: list[float] = []  # after each control period
        vr.on_period.append(lambda robot: distance_m.append(float(robot.distance_m)))
        vr.start()
    except Exception as e:  # tell the parent why, instead of leaving it waiting
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", bus.path))
    while True:
        try:
            cmd, *arg = conn.recv()
        except EOFError:
            return
        if cmd == "distance_after":  # the model as it was after arg[0] control periods
            k = min(arg[0], len(distance_m))
            conn.send(distance_m[k - 1] if k > 0 else 0.0)
        elif cmd == "silence":
            vr.silence(arg[0])
            conn.send(True)
        elif cmd == "reset":  # back to the start pose, terrain unchanged: the model rebuilt,
            # its sensor noise drawn from arg[0] (the episode's noise seed)
            time.sleep(RESET_QUIET_S)  # a SYNC_WRITE still on the bus lands before the rebuild
            noise_seed = arg[0] if arg else seed
            vr.replace_model(robot_model(sim, terrain, noise_seed, robot_params) or
                             BipedModel(terrain, seed=noise_seed, robot=robot_params or NOMINAL))
            distance_m.clear()
            conn.send(True)
        elif cmd == "stop":
            conn.send(True)
            return


def episode_noise_seed(seed: int, episode: int) -> int:
    """The virtual robot's sensor-noise seed for one episode (VirtualRobotProcess.reset): from
    the rig's seed and the episode number, so runs are reproducible. The model the rig starts
    with (before any reset: the parity walks) draws from `seed` itself."""
    return int(np.random.SeedSequence([seed, episode, 3]).generate_state(1)[0])


class VirtualRobotProcess:
    """sim2d.virtual_robot.VirtualRobot on a pty, in a child process; `path` is the bus.
    robot_params: the sim2d.RobotParams it models (None: the nominal robot); sim: whose model
    serves the bus (sim2d, or sim3d's MuJoCo robot)."""

    def __init__(self, terrain: str, seed: int, robot_params=None, sim: str = "sim2d"):
        self.seed = seed
        self.resets = 0       # episodes begun by reset(): the next reset's episode is resets + 1
        ctx = mp.get_context("spawn")
        self._ask_lock = threading.Lock()
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_virtual_robot_main, args=(child, terrain, seed, robot_params, sim),
                                   daemon=True)
        self.process.start()
        deadline = time.monotonic() + 60
        while not self._conn.poll(0.05):
            if not self.process.is_alive() or time.monotonic() > deadline:
                self.close()
                raise HilError(f"the virtual robot process did not start (exit code {self.process.exitcode})")
        status, detail = self._conn.recv()
        if status != "ready":
            self.close()
            raise HilError(f"the virtual robot failed to start: {detail}")
        self.path: str = detail

    def _ask(self, *cmd):
        # One question at a time: a trainer's reset and a watcher's distance_after may come from
        # two threads, and a Connection interleaving them corrupts both messages.
        with self._ask_lock:
            self._conn.send(cmd)
            if not self._conn.poll(10):
                raise HilError(f"the virtual robot did not answer {cmd[0]!r}")
            return self._conn.recv()

    def distance_after(self, periods: int) -> float:
        """The distance walked (m) as it was after `periods` control periods (SYNC_WRITEs)."""
        return self._ask("distance_after", periods)

    def silence(self, device_id: int) -> None:
        self._ask("silence", device_id)

    def reset(self, episode: int | None = None) -> None:
        """The robot back in its start pose on the same terrain (its model rebuilt; distances
        count from here) for `episode` (default: this rig's resets counted, 1, 2, ...). Its
        sensor noise is drawn afresh for each episode, as sim2d draws it at each reset, from
        episode_noise_seed(seed, episode): two episodes' noise differ, a run repeated draws
        the same. Put the firmware in IDLE first: no SYNC_WRITE may land meanwhile."""
        self.resets += 1
        self._ask("reset", episode_noise_seed(self.seed, self.resets if episode is None else episode))

    def close(self) -> None:
        try:
            if self.process.is_alive():
                self._ask("stop")
        except (HilError, OSError, EOFError):
            pass
        self.process.join(3)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(3)


# ---- the firmware --------------------------------------------------------------------------

def firmware_path(kind: str) -> Path:
    if kind not in FIRMWARES:
        raise UserError(f"unknown firmware {kind!r}: choose one of {', '.join(FIRMWARES)}")
    path = {"native": paths.NATIVE_FIRMWARE, "qemu": paths.QEMU_FIRMWARE_ELF,
            "cm530-emu": paths.PIO_BUILD / "cm530" / "firmware.bin"}[kind]
    if not path.is_file():
        raise UserError(f"{path} is not built: run `make firmware` in the checkout (PlatformIO, offline)")
    if kind == "qemu" and not shutil.which("qemu-system-arm"):
        raise UserError("qemu-system-arm is not installed: run `make setup`")
    if kind == "cm530-emu":
        try:
            import cm530emu  # noqa: F401  (cm530emu/, needs unicorn)
        except ImportError as exc:
            raise UserError(f"the CM-530 emulator cannot load ({exc}): run `make setup`") from None
    return path


def firmware_command(kind: str, host_tty: str, bus_tty: str, flash_file: Path,
                     period_ms: int | None = None, bus_timeout_us: int = HIL_BUS_TIMEOUT_US) -> list[str]:
    """The command line that boots `kind` with its host link and servo bus on the given ttys."""
    image = firmware_path(kind)
    if kind == "native":
        cmd = [str(image), "--host", host_tty, "--bus", bus_tty, "--flash", str(flash_file),
               "--bus-timeout-us", str(bus_timeout_us)]
        return cmd + (["--period-ms", str(period_ms)] if period_ms else [])
    if "," in str(flash_file):
        raise UserError(f"{flash_file}: QEMU's option syntax cannot carry a comma in the flash file path")
    # The board reads its options from the semihosting command line (firmware/boards/qemu_stm32vl).
    # -icount: guest time follows the instructions it runs (and real time while it sleeps in
    # WFI), not the host clock, so a loaded host cannot stretch the guest's bus timeouts.
    # (Without it, runs once failed within a few cycles: stm32f1_micros() stepped back 1 ms
    # when SysTick was delivered late; fixed in firmware/boards/stm32f1/stm32f1.c.)
    return ["qemu-system-arm", "-M", "stm32vldiscovery", "-display", "none", "-monitor", "none",
            "-icount", "shift=5,sleep=on",
            "-semihosting-config", f"enable=on,target=native,arg=firmware.elf,arg=--flash,arg={flash_file},"
            f"arg=--bus-timeout-us,arg={bus_timeout_us}",
            "-serial", host_tty, "-serial", bus_tty, "-kernel", str(image)]


class Firmware:
    """One firmware process; kill() is a power cut, start() a power-on with the same flash."""

    def __init__(self, kind: str, host_tty: str, bus_tty: str, workdir: Path, period_ms: int | None = None):
        self.kind = kind
        self.workdir = workdir
        self.flash_file = workdir / FLASH_FILE_NAME
        self.cmd = firmware_command(kind, host_tty, bus_tty, self.flash_file, period_ms)
        self.process: subprocess.Popen | None = None
        self.boots = 0

    def start(self) -> None:
        log = (self.workdir / f"firmware-{self.boots}.log").open("wb")
        self.process = subprocess.Popen(self.cmd, cwd=self.workdir, stdin=subprocess.DEVNULL,
                                        stdout=log, stderr=subprocess.STDOUT)
        log.close()
        self.boots += 1

    def kill(self) -> None:
        """SIGKILL: the firmware gets no chance to finish a flash write."""
        if self.process and self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(10)

    def check_alive(self) -> None:
        if self.process is None or self.process.poll() is not None:
            log = self.workdir / f"firmware-{self.boots - 1}.log"
            tail = log.read_text(errors="replace")[-800:] if log.exists() else ""
            raise HilError(f"the {self.kind} firmware exited (code {self.process and self.process.returncode}): "
                           f"{tail}")


# ---- the rig -------------------------------------------------------------------------------

class HilRig:
    """Firmware + virtual robot + host link through a bridge (bipedq.bridge.PtyBridge; the test
    rigs' bipedq_rigs.rig.FaultRig puts a fault proxy there instead).

    with HilRig("native", terrain="flat") as rig:
        with rig.link() as link: ...
    """

    def __init__(self, firmware: str = "native", terrain: str = "flat", seed: int = 0,
                 workdir: Path | None = None, period_ms: int | None = None,
                 robot_params=None, sim: str = "sim2d"):
        firmware_path(firmware)  # fail before starting anything
        self.kind, self.terrain, self.seed = firmware, terrain, seed
        self.robot_params = robot_params     # the virtual robot's sim2d.RobotParams (None: nominal)
        self.sim = sim                       # whose model the virtual robot serves
        self._own_workdir = workdir is None
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix=f"bipedq-hil-{firmware}-"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.period_ms = period_ms
        self.robot: VirtualRobotProcess | None = None
        self.firmware_pty = self.host_pty = None
        self.bridge: PtyBridge | None = None
        self.firmware: Firmware | None = None

    def _make_bridge(self, firmware_fd: int, host_fd: int) -> PtyBridge:
        """What joins the firmware's pty to the host's: a plain bridge."""
        return PtyBridge(firmware_fd, host_fd)

    def __enter__(self) -> "HilRig":
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        if self.kind == "cm530-emu":
            return self._start_cm530_emu()
        self.robot = VirtualRobotProcess(self.terrain, self.seed, self.robot_params, self.sim)
        self.firmware_pty, self.host_pty = Pty(), Pty()
        self.bridge = self._make_bridge(self.firmware_pty.master, self.host_pty.master)
        self.bridge.start()
        self.firmware = Firmware(self.kind, self.firmware_pty.path, self.robot.path, self.workdir, self.period_ms)
        self.power_on()

    def _start_cm530_emu(self) -> None:
        """The cm530 image on the emulated STM32F103RE (cm530emu/): one process is
        the board and the virtual robot on its USART1, lock-stepped in emulated time; its USART3
        is the firmware pty. It is this rig's firmware (kill() = power cut) and robot at once."""
        from cm530emu.rig import EmulatedCm530

        if self.sim != "sim2d":
            raise UserError(f"--firmware cm530-emu serves sim2d's virtual robot on its bus, not {self.sim}")
        self.firmware_pty, self.host_pty = Pty(), Pty()
        self.bridge = self._make_bridge(self.firmware_pty.master, self.host_pty.master)
        self.bridge.start()
        self.firmware = self.robot = EmulatedCm530(self.firmware_pty.path, self.workdir / FLASH_FILE_NAME,
                                                   self.terrain, self.seed, self.robot_params, workdir=self.workdir)
        self.power_on()

    @property
    def host_url(self) -> str:
        """What RobotLink opens: the host end of the link, past the bridge."""
        return self.host_pty.path

    def link(self, timeout_s: float = 1.0, retries: int = 5):
        from bipedq.link.client import RobotLink

        return RobotLink(self.host_url, timeout_s=timeout_s, retries=retries)

    def power_on(self, wait: bool = True) -> None:
        self.firmware.start()
        if wait:
            self.wait_booted()

    def wait_booted(self, timeout_s: float = BOOT_TIMEOUT_S) -> M.Info:
        """Hello until the firmware answers (QEMU takes a moment to boot)."""
        from bipedq.link.client import LinkError

        deadline = time.monotonic() + timeout_s
        with self.link(timeout_s=0.3, retries=0) as link:
            while True:
                self.firmware.check_alive()
                try:
                    return link.hello()
                except LinkError:
                    if time.monotonic() > deadline:
                        raise HilError(f"the {self.kind} firmware did not answer hello within {timeout_s:.0f} s "
                                           f"(logs in {self.workdir})") from None

    def close(self) -> None:
        if self.firmware:
            self.firmware.kill()
        if self.bridge and self.bridge.is_alive():
            self.bridge.stop()
        for p in (self.firmware_pty, self.host_pty):
            if p:
                p.close()
        if self.robot:
            self.robot.close()
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)


def wait_active(link, generation: int, timeout_s: float = 3.0) -> M.TableStatus:
    """TABLE_STATUS once the committed `generation` is in force: the firmware switches tables
    only at a control-cycle boundary, a moment after it acknowledged the commit."""
    deadline = time.monotonic() + timeout_s
    while True:
        status = link.table_status()
        if status.active_generation == generation or time.monotonic() > deadline:
            return status
        time.sleep(0.005)


# ---- a closed-loop walk --------------------------------------------------------------------

@dataclass
class WalkResult:
    """What the firmware did, from its telemetry, and where the virtual robot got to."""

    actions: list[int] = field(default_factory=list)      # action at the first cycle of each phase
    experiences: list[int] = field(default_factory=list)
    phases: list[int] = field(default_factory=list)
    distance_m: float = 0.0
    fallen: bool = False
    safe_mode: bool = False
    faults: int = 0
    cycles: int = 0           # telemetry frames since the walk began
    walk_cycles: int = 0      # of which WALK cycles of the phases counted (each one SYNC_WRITE)
    missed_frames: int = 0
    cycle_us: list[int] = field(default_factory=list)
    compute_us: list[int] = field(default_factory=list)
    zmp_dmm: list[tuple[int, int]] = field(default_factory=list)
    telemetry: list = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.actions)


def walk(rig: HilRig, link, steps: int, timeout_s: float = 5.0, keep_telemetry: bool = False) -> WalkResult:
    """WALK for `steps` gait phases (or until the robot falls / goes to SAFE), then IDLE."""
    result = WalkResult()
    link.set_telemetry(1)
    link.set_mode(M.Mode.WALK)
    last_phase, last_cycle, walking = 0, None, False
    for t in link.telemetry(timeout_s=timeout_s):
        if t.mode == M.Mode.WALK:
            walking = True
        if not walking:
            continue  # IDLE cycles from before the mode change
        if last_cycle is not None and t.cycle != last_cycle + 1:
            result.missed_frames += max(0, t.cycle - last_cycle - 1)
        last_cycle = t.cycle
        result.cycles += 1
        if t.phase or t.mode != M.Mode.WALK:
            result.faults |= t.faults  # not while settling: the robot is still being set down
        if keep_telemetry:
            result.telemetry.append(t)
        if t.mode == M.Mode.SAFE:
            result.safe_mode = True
            result.fallen = bool(t.faults & M.Fault.FALLEN)  # the firmware saw the fall
            break
        if t.mode != M.Mode.WALK:
            break
        if t.phase and t.phase != last_phase and len(result.actions) == steps:
            break  # phase `steps + 1` began: `steps` phases are done
        result.walk_cycles += 1
        result.cycle_us.append(t.cycle_us)
        result.compute_us.append(t.compute_us)
        result.zmp_dmm.append((t.zmp_x_dmm, t.zmp_y_dmm))
        if t.phase and t.phase != last_phase:
            result.actions.append(t.action)
            result.experiences.append(t.experience)
            result.phases.append(t.phase)
        last_phase = t.phase
    else:
        rig.firmware.check_alive()
    # Where the robot was when the last counted cycle ended (the Python env stops there too):
    # every WALK cycle sent one SYNC_WRITE, i.e. advanced the model one period.
    distance_m = rig.robot.distance_after(result.walk_cycles)
    link.set_mode(M.Mode.IDLE)
    link.set_telemetry(0)
    result.distance_m = distance_m
    return result


@dataclass
class Comparison:
    hil: WalkResult
    python: object                # bipedq.evaluate.EvalResult
    matching_actions: int
    compared_phases: int

    @property
    def action_agreement(self) -> float:
        return self.matching_actions / self.compared_phases if self.compared_phases else 1.0

    @property
    def distance_error(self) -> float:
        """|HIL - Python| / |Python| (0 when both are 0)."""
        ref = abs(self.python.distance_m)
        diff = abs(self.hil.distance_m - self.python.distance_m)
        return diff / ref if ref > 1e-9 else (0.0 if diff < 1e-9 else float("inf"))


def compare(hil: WalkResult, python) -> Comparison:
    """Phase by phase; a phase one side ran and the other did not counts as a mismatch."""
    n = max(len(hil.actions), len(python.actions))
    matches = sum(1 for a, b in zip(hil.actions, python.actions) if a == b)
    return Comparison(hil, python, matches, n)


def run_hil(firmware: str, table_path: Path, terrain: str, steps: int, seed: int = 0,
            period_ms: int | None = None, keep_telemetry: bool = False, progress=None,
            robot_params=None, sim: str = "sim2d") -> tuple[Comparison, dict]:
    """Evaluate the table in Python, then boot, upload and walk the firmware as many phases (the
    Python walk's, when it ends crossing the seesaw), both on `robot_params` (a sim2d.RobotParams,
    None: the nominal robot) in `sim` (sim2d or sim3d); (comparison, link/upload facts)."""
    from bipedq.evaluate import evaluate_table
    from bipedq.tablefile import read_table_file

    table = read_table_file(table_path)
    data = Path(table_path).read_bytes()
    python = evaluate_table(table, terrain, seed=seed, max_steps=steps, robot=robot_params, sim=sim)
    if python.crossed:       # the seesaw episode ends at the board's far end: so does the walk
        steps = python.steps
    facts: dict = {}
    with HilRig(firmware, terrain=terrain, seed=seed, period_ms=period_ms, robot_params=robot_params,
                sim=sim) as rig:
        with rig.link() as link:
            info = link.hello()
            if info.profile_hash != table.profile_hash:
                raise UserError(f"the {firmware} firmware was built from robot profile 0x{info.profile_hash:08X}, "
                                f"{table_path} from 0x{table.profile_hash:08X}: rebuild the firmware "
                                "(make -C firmware -f pio.mk build) or retrain, from the same profile")
            facts["board"] = M.Board(info.board).name.lower()
            t0 = time.monotonic()
            ack = link.upload_table(data, progress=progress)
            facts["upload_s"] = time.monotonic() - t0
            wait_active(link, ack.active_generation)
            facts["generation"] = ack.active_generation
            facts["table_bytes"] = len(data)
            hil = walk(rig, link, steps, keep_telemetry=keep_telemetry)
    return compare(hil, python), facts
