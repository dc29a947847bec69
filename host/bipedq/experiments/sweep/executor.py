"""Run jobs with dependencies on this machine's cores or on a Ray cluster, resumably, with one
progress view. Used by `bipedq sweep` and `bipedq report`; nothing here knows about training.

A job is a module-level function `fn(arg, progress)` run with the working directory set to a
root folder (the sweep's --out, the report's runs): every path it uses is relative to that root.
It declares the files it reads (`reads`) and the one folder it writes (`writes`), so that on a
Ray worker, where the driver's disk is not there, the executor can lay those files out in a
temporary root, run the job there, and send back the files it wrote, which the driver writes
under its own root. Nothing depends on a shared filesystem.

`progress(episodes_done, files=None)` is the job's way to say how far it is; `files` (paths
under the root -> bytes, written on the driver in that order) is a resumable snapshot, wanted
only where the job's files do not land on the driver's disk by themselves
(`progress.files_wanted`: True on Ray, False for local processes).

Runners:
- LocalRunner: a process pool (spawn) over this machine's cores. Each worker dies with the
  driver (Linux PR_SET_PDEATHSIG), so a killed driver never leaves a worker writing into a run
  that the next driver resumes; workers sit in their own process group, so Ctrl-C reaches the
  driver only, and the driver forwards exactly one SIGINT to each running job (a training run
  then finishes its episode, checkpoints and stops: bipedq train's first Ctrl-C).
- RayRunner: each job a Ray generator task with `num_cpus` declared; it streams its progress
  and snapshots, then the files it wrote.
"""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import queue
import signal
import sys
import tempfile
import threading
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from bipedq.errors import UserError

INSTALL_RAY = 'pip install -e ".[cluster]"'


class Interrupted(Exception):
    """A job stopped on request (Ctrl-C) after saving what lets it resume."""


@dataclass
class Job:
    key: str                                  # unique; the run's name
    fn: Callable[[Any, Callable], Any]        # module-level: fn(arg, progress) -> result
    arg: Any
    deps: tuple[str, ...] = ()                # keys of jobs that must be done first
    reads: tuple[str, ...] = ()               # files under the root it reads (besides `writes`)
    writes: str | None = None                 # the folder under the root it writes
    cpus: float = 1.0                         # what a Ray task of it declares (num_cpus)
    work: int = 0                             # episodes it runs in all (progress, ETA)
    work_done: int = 0                        # of them, done before this invocation (resumed)
    complete: bool = False                    # already done: skipped
    problem: str | None = None                # known to be wrong before it runs: its failure


@dataclass
class Outcome:
    results: dict[str, Any] = field(default_factory=dict)    # key -> what fn returned
    failed: dict[str, str] = field(default_factory=dict)     # key -> error line
    skipped: list[str] = field(default_factory=list)         # found complete
    interrupted: list[str] = field(default_factory=list)     # stopped, resumable
    wall_s: float = 0.0
    episodes_run: int = 0

    @property
    def ok(self) -> bool:
        return not self.failed and not self.interrupted

    def exit_code(self) -> int:
        return 130 if self.interrupted else (1 if self.failed else 0)


def error_line(e: BaseException) -> str:
    """One line saying what went wrong: a UserError's message, else the exception and its text."""
    text = str(e).strip().splitlines()
    first = text[0] if text else ""
    if isinstance(e, (UserError, Interrupted)):
        return first
    return f"{type(e).__name__}: {first}" if first else type(e).__name__


def _detail(e: BaseException) -> str:
    cause = getattr(e, "__cause__", None)     # a process pool's _RemoteTraceback holds the worker's
    if cause is not None and "Traceback" in str(cause):
        return str(cause).strip().strip('"').strip()
    return "".join(traceback.format_exception(type(e), e, e.__traceback__))


def write_files(root: Path, files: dict[str, bytes]) -> None:
    """Write files (paths relative to root) in order, each atomically."""
    for rel, data in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".part")
        tmp.write_bytes(data)
        os.replace(tmp, path)


def read_files(root: Path, job: Job) -> dict[str, bytes]:
    """The job's inputs as bytes: its reads, and what its folder already holds (to resume)."""
    files = {rel: (root / rel).read_bytes() for rel in job.reads}
    if job.writes:
        folder = root / job.writes
        if folder.is_dir():
            for p in sorted(folder.rglob("*")):
                if p.is_file() and not p.name.endswith((".part", ".tmp")):
                    files[p.relative_to(root).as_posix()] = p.read_bytes()
    return files


# ---- local processes --------------------------------------------------------------------------

_worker_queue = None


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() == 1:       # the driver died before prctl took effect
            os._exit(1)


def _init_local_worker(events) -> None:
    global _worker_queue
    _worker_queue = events
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")     # one core per job, as Ray sets for a num_cpus=1 task
    os.setpgrp()                 # out of the terminal's process group: Ctrl-C is the driver's
    _die_with_parent()


def _local_call(key: str, fn, arg, root: str):
    events = _worker_queue
    os.chdir(root)
    events.put(("start", key, os.getpid()))

    def progress(done: int, files=None) -> None:
        events.put(("progress", key, int(done), None))
    progress.files_wanted = False
    return fn(arg, progress)


class LocalRunner:
    """Jobs in `processes` worker processes of this machine."""

    def __init__(self, processes: int):
        if processes < 1:
            raise UserError(f"--jobs must be at least 1, not {processes}")
        self.processes = processes
        ctx = multiprocessing.get_context("spawn")
        self._events = ctx.Queue()
        self._pool = ProcessPoolExecutor(processes, mp_context=ctx, initializer=_init_local_worker,
                                         initargs=(self._events,))
        self._futures: dict = {}           # future -> key
        self._pids: dict[str, int] = {}    # running key -> worker pid
        self._stopping = False

    def describe(self) -> str:
        return f"{self.processes} local process" + ("es" if self.processes > 1 else "")

    def submit(self, job: Job, root: Path) -> None:
        # Absolute: a worker runs job after job, and each one's chdir would move a relative root.
        self._futures[self._pool.submit(_local_call, job.key, job.fn, job.arg,
                                        str(Path(root).resolve()))] = job.key

    def busy(self) -> bool:
        return any(not f.done() for f in self._futures)

    def free_slots(self) -> int:
        """Jobs it can start now: nothing waits in the pool's own queue, where Ctrl-C could not
        cancel it."""
        return self.processes - len(self._futures)

    def _drain(self) -> list[tuple]:
        out = []
        while True:
            try:
                ev = self._events.get_nowait()
            except queue.Empty:
                return out
            if ev[0] == "start":
                self._pids[ev[1]] = ev[2]
                if self._stopping:           # began as we were stopping: stop it too
                    self._signal(ev[2], signal.SIGINT)
            out.append(ev)

    def poll(self, timeout: float) -> list[tuple]:
        finished, _ = wait(list(self._futures), timeout=timeout, return_when=FIRST_COMPLETED)
        events = []     # the finished first: a worker's next start may already be queued
        for fut in finished:
            key = self._futures.pop(fut)
            self._pids.pop(key, None)
            if fut.cancelled():
                continue
            e = fut.exception()
            if e is None:
                events.append(("done", key, fut.result(), None))
            else:
                events.append(("failed", key, e, _detail(e)))
        return events + self._drain()

    @staticmethod
    def _signal(pid: int, sig) -> None:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass

    def interrupt(self) -> None:
        """Cancel what has not started; ask each running job to stop (one SIGINT)."""
        self._stopping = True
        for fut in self._futures:
            fut.cancel()
        for pid in self._pids.values():
            self._signal(pid, signal.SIGINT)

    def kill(self) -> None:
        for pid in self._pids.values():
            self._signal(pid, signal.SIGKILL)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


# ---- Ray ----------------------------------------------------------------------------------------

def import_ray():
    try:
        import ray
    except ImportError:
        raise UserError(f"--ray needs Ray, an optional extra: {INSTALL_RAY} "
                        "(or pip install 'ray>=2')") from None
    return ray


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A UserError at once when nothing listens at HOST:PORT (ray.init would wait minutes)."""
    import socket
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        raise UserError(f"--ray {address}: expected auto, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise UserError(f"--ray {address}: no Ray cluster answers there ({e.strerror or e}); start "
                        "one with `ray start --head` (docs/sweeps.md)") from None


def _ray_job(key: str, fn, arg, files_in: dict[str, bytes], writes: str | None):
    """The body of a Ray task (a generator): lay the inputs out in a temporary root, run the job
    there in a thread, stream its events, then send back the files it wrote or changed, in the
    order it last wrote them (so the driver's copy is consistent at every step)."""
    yield ("start", key, os.getpid())
    events: queue.Queue = queue.Queue()
    box: dict = {}
    with tempfile.TemporaryDirectory(prefix="bipedq-job-") as tmp:
        root = Path(tmp)
        write_files(root, files_in)
        if writes:
            (root / writes).mkdir(parents=True, exist_ok=True)

        def progress(done: int, files=None) -> None:
            events.put(("progress", key, int(done), files))
        progress.files_wanted = True

        def target() -> None:
            try:
                box["result"] = fn(arg, progress)
            except BaseException as e:       # noqa: BLE001 - handed to the driver below
                box["error"] = e
            finally:
                events.put(None)

        old_cwd = os.getcwd()
        os.chdir(root)           # one task at a time in a Ray worker process
        try:
            thread = threading.Thread(target=target, name=f"job {key}", daemon=True)
            thread.start()
            while (ev := events.get()) is not None:
                yield ev
            thread.join()
        finally:
            os.chdir(old_cwd)
        if "error" in box:
            raise box["error"]
        out = []
        if writes:
            for p in (root / writes).rglob("*"):
                if p.is_file():
                    rel, data = p.relative_to(root).as_posix(), p.read_bytes()
                    if files_in.get(rel) != data:
                        out.append((p.stat().st_mtime_ns, rel, data))
        yield ("done", key, box["result"], {rel: data for _, rel, data in sorted(out)})


class RayRunner:
    """Jobs as Ray tasks. address: "auto" (RAY_ADDRESS, or the cluster `ray start` started on
    this machine; with neither, a local Ray instance over this machine's cores), or a cluster's
    address (HOST:6379 from a node of it, ray://HOST:10001 from outside). An already
    initialised Ray (tests, benchmarks) is used as it is."""

    def __init__(self, address: str = "auto", **init_kwargs):
        ray = self._ray = import_ray()
        self._started = False
        if not ray.is_initialized():
            if address != "auto":
                check_reachable(address)
            kwargs = {"include_dashboard": False, "log_to_driver": False, **init_kwargs}
            try:
                ray.init(address=None if address == "auto" else address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise UserError(f"--ray {address}: cannot reach a Ray cluster ({error_line(e)}); "
                                "start one with `ray start --head` (docs/sweeps.md)") from None
            self._started = True
        self._task = ray.remote(_ray_job)
        self._gens: dict = {}           # ObjectRefGenerator -> key

    def describe(self) -> str:
        res = self._ray.cluster_resources()
        nodes = len([n for n in self._ray.nodes() if n.get("Alive")])
        return f"Ray, {res.get('CPU', 0):g} CPUs on {nodes} node" + ("s" if nodes != 1 else "")

    def submit(self, job: Job, root: Path) -> None:
        gen = self._task.options(num_cpus=job.cpus, name=job.key).remote(
            job.key, job.fn, job.arg, read_files(root, job), job.writes)
        self._gens[gen] = job.key

    def busy(self) -> bool:
        return bool(self._gens)

    def free_slots(self) -> int:
        """As many tasks as the cluster has CPUs for now, and two more queued (each task's
        input files travel when it is submitted)."""
        cpus = int(self._ray.cluster_resources().get("CPU", 1))
        return max(1, cpus) + 2 - len(self._gens)

    def poll(self, timeout: float) -> list[tuple]:
        ray = self._ray
        if not self._gens:
            time.sleep(timeout)
            return []
        ready, _ = ray.wait(list(self._gens), num_returns=1, timeout=timeout)
        if ready:
            ready, _ = ray.wait(list(self._gens), num_returns=len(self._gens), timeout=0)
        events = []
        for gen in ready:
            key = self._gens[gen]
            try:
                ref = next(gen)
            except StopIteration:
                del self._gens[gen]
                continue
            try:
                events.append(ray.get(ref))
            except Exception as e:       # noqa: BLE001 - a task's error, or a lost worker
                cause = getattr(e, "cause", None) or e
                events.append(("failed", key, cause, str(e)))
                del self._gens[gen]
        return events

    def interrupt(self) -> None:
        """Stop every task: each run keeps the last checkpoint that came back."""
        for gen in list(self._gens):
            try:
                self._ray.cancel(gen, force=True)
            except Exception:            # noqa: BLE001 - already finished
                pass
        self._gens.clear()

    kill = interrupt

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()


# ---- the scheduler ------------------------------------------------------------------------------

@dataclass
class Status:
    """What the progress view shows."""
    title: str
    runner: str
    total: int
    done: int
    failed: dict[str, str]
    running: list[tuple[str, int, int]]       # (key, episodes done, episodes)
    waiting: int
    episodes_run: int                         # this invocation
    episodes_left: int
    elapsed_s: float

    @property
    def rate(self) -> float:
        return self.episodes_run / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        if self.episodes_left == 0:
            return 0.0
        return self.episodes_left / self.rate if self.rate > 0 else None


def run(jobs: list[Job], root: str | Path, runner, view=None, journal: Path | None = None,
        title: str = "") -> Outcome:
    """Run every job whose dependencies are done, as soon as they are, on `runner`, until all
    are done or failed (a failed job's dependents fail with it; the others go on). Ctrl-C asks
    the running jobs to stop resumably, then returns with them in Outcome.interrupted."""
    from bipedq.experiments.sweep.view import make_view
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    view = view or make_view()
    by_key: dict[str, Job] = {}
    for j in jobs:
        if j.key in by_key:
            raise ValueError(f"two jobs named {j.key}")
        by_key[j.key] = j
    for j in jobs:
        for d in j.deps:
            if d not in by_key:
                raise ValueError(f"{j.key} needs {d}, which is not a job")
    out = Outcome()
    state = {j.key: "waiting" for j in jobs}
    done_now = {j.key: j.work_done for j in jobs}
    for j in jobs:
        if j.complete:
            state[j.key] = "done"
            out.skipped.append(j.key)
            done_now[j.key] = j.work
        elif j.problem:
            state[j.key] = "failed"
            out.failed[j.key] = j.problem
    base = dict(done_now)
    where = runner.describe()
    t0 = time.perf_counter()
    log = open(journal, "a") if journal else None

    def note(line: str) -> None:
        if log:
            log.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {line}\n")
            log.flush()

    def status() -> Status:
        live = [k for k, s in state.items() if s not in ("done", "failed")]
        return Status(title, where, len(jobs), sum(s == "done" for s in state.values()), dict(out.failed),
                      [(k, done_now[k], by_key[k].work) for k, s in state.items() if s == "running"],
                      sum(s in ("waiting", "queued") for s in state.values()),
                      sum(done_now[k] - base[k] for k in state),
                      sum(max(0, by_key[k].work - done_now[k]) for k in live),
                      time.perf_counter() - t0)

    def fail(key: str, line: str, detail: str = "") -> None:
        state[key] = "failed"
        out.failed[key] = line
        note(f"failed {key}: {line}")
        if detail:
            note("  " + detail.rstrip().replace("\n", "\n  "))
        view.event(f"FAILED {key}: {line}", status())

    def started(key: str) -> None:
        """The journal's and the view's start line, at the episode the job starts from."""
        note(f"start {key} at episode {done_now[key]}")
        view.event(f"start {key}" + (f" (resuming at episode {done_now[key]})" if done_now[key] else ""),
                   status())

    def handle(ev: tuple) -> None:
        kind, key = ev[0], ev[1]
        if state.get(key) in ("done", "failed", "interrupted"):
            return            # a late start/progress message of a job already finished
        if kind == "start":
            state[key] = "running"
            started(key)
        elif kind == "progress":
            done_now[key] = max(done_now[key], ev[2])
            if ev[3]:
                write_files(root, ev[3])
        elif kind == "done":
            if state[key] == "queued":      # finished before its start message came
                started(key)
            if ev[3]:
                write_files(root, ev[3])
            state[key] = "done"
            done_now[key] = by_key[key].work
            out.results[key] = ev[2]
            note(f"done {key}")
            view.event(f"done {key}", status())
        elif kind == "failed":
            e = ev[2]
            if isinstance(e, (Interrupted, KeyboardInterrupt)):
                state[key] = "interrupted"
                out.interrupted.append(key)
                note(f"interrupted {key}: {error_line(e)}")
                view.event(f"interrupted {key}: {error_line(e)}", status())
            else:
                fail(key, error_line(e) if isinstance(e, BaseException) else str(e), ev[3] or "")

    def submit_ready() -> None:
        free = runner.free_slots()
        for key, s in list(state.items()):
            if s != "waiting":
                continue
            job = by_key[key]
            bad = [d for d in job.deps if state[d] == "failed"]
            if bad:
                fail(key, f"needs {bad[0]}, which failed")
            elif free > 0 and all(state[d] == "done" for d in job.deps):
                state[key] = "queued"
                runner.submit(job, root)
                free -= 1

    view.start(status())
    note(f"{len(jobs)} jobs on {where}: {len(out.skipped)} found complete")
    try:
        try:
            while True:
                submit_ready()
                if not any(s in ("queued", "running") for s in state.values()):
                    break
                for ev in runner.poll(0.5):
                    handle(ev)
                view.update(status())
        except KeyboardInterrupt:
            view.event("interrupted: asking the running jobs to checkpoint and stop "
                       "(Ctrl-C again stops at once)", status())
            runner.interrupt()
            try:
                while runner.busy():
                    for ev in runner.poll(0.5):
                        handle(ev)
                    view.update(status())
            except KeyboardInterrupt:
                runner.kill()
            for key, s in state.items():
                if s in ("queued", "running"):
                    state[key] = "interrupted"
                    out.interrupted.append(key)
            for key, s in state.items():
                if s == "waiting":
                    out.interrupted.append(key)
    finally:
        runner.close()
        out.wall_s = time.perf_counter() - t0
        out.episodes_run = sum(done_now[k] - base[k] for k in state)
        view.stop(status())
        note(f"end: {len(jobs) - len(out.failed) - len(out.interrupted)} done, {len(out.failed)} failed, "
             f"{len(out.interrupted)} interrupted, {out.wall_s:.1f} s")
        if log:
            log.close()
    return out
