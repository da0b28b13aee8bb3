"""Sweeps: a grid of settings becomes one ``pcrl.train`` task per point, run on a process pool or on Ray.

A grid is a list of envs, an optional preset and settings (any ``pcrl train`` setting; a list of
more than one value sweeps it). It expands to tasks, the product of the envs and every swept
setting, each one ``pcrl.train(config, DIR/runs/<name>, resume=True)``. The sweep directory holds::

    DIR/sweep.json          the grid and the task list (name, env, settings, resolved config or error)
    DIR/status.json         each task's state (done / failed / pending / running), attempts, error, seconds
    DIR/runs/<name>/        each task's run directory (pcrl.run's files; result.json marks it finished)
    DIR/logs/<name>.log     each task's output, every attempt appended, with its pid and host
    DIR/report/             what ``write_report`` writes (markdown, CSV, bar charts)
    DIR/.lock               one sweep process drives the directory at a time

Restarts and failures:

- A finished run (its result.json) is never recomputed: starting the same sweep again skips it.
  A sweep killed mid-way and started again (the same command, or ``pcrl sweep --resume DIR``)
  runs what is left; a task that was killed mid-run resumes from its last checkpoint (the run
  layer's ``resume=True``), which repeats the uninterrupted run.
- A task that fails (an exception, a killed worker process, a lost Ray node) is retried up to
  ``retries`` times, each time from its checkpoint; then it is recorded as failed with its error
  and its log, the other tasks go on, and ``run_sweep`` reports it (``pcrl sweep`` exits 1).
  A task whose settings are invalid (``ValueError`` from the config) fails at once, without
  retries; so does one whose run directory holds a run with other settings.
- Worker processes on the local pool die with the sweep process (``PR_SET_PDEATHSIG`` on Linux),
  so a killed sweep leaves no run locked.

Engines: the default is a local pool of ``workers`` processes (spawn context; a worker runs one
task at a time and task after task, so torch loads once per worker; a worker that dies takes only
its current task with it, and a new one replaces it). ``ray="local"`` starts a local Ray
(``ray.init(num_cpus=workers)``), ``ray=ADDRESS`` or ``"auto"`` joins a running cluster; each task
asks Ray for its CPUs (the larger of its ``torch_threads`` and ``env_threads``). Every worker is
single-threaded by default: the tasks keep ``torch_threads=1`` and ``env_threads=1`` unless the
grid sets them, and ``OMP_NUM_THREADS`` is the task's thread count. Ray is an optional extra
(``pip install 'pcrl[ray]'``), imported only when asked for.

Results come back as files, not through Ray's object store: a task writes its run directory
and its log under DIR, and returns only a small status (and its final metrics) to the sweep
process. On a cluster, DIR must therefore be on storage every node sees at the same path (NFS,
a shared volume), and pcrl must be installed on every node. Without shared storage the runs
would land on each worker's local disk, where the report cannot read them; the sweep checks
that a finished task's result.json is visible to it and records the task as failed, with a
message saying so, when it is not.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pcrl import io as pio
from pcrl.run import RESULT_FILE, RunError
from pcrl.sweep_grid import (
    FIXED_SETTINGS,
    LOGS_DIR,
    NAME_SETTINGS,
    PLURAL_FLAGS,
    REPORT_DIR,
    RUNS_DIR,
    STATUS_FILE,
    SWEEP_FILE,
    SWEEP_VERSION,
    TOML_KEYS,
    Grid,
    Task,
    add_sweep_arguments,
    expand,
    log_path_of,
    parse_values,
    read_status,
    read_sweep,
    read_toml,
    run_dir_of,
    settings_from_args,
)
from pcrl.sweep_report import write_report

#: Exceptions of a task that a retry cannot fix (their names; the classes live in pcrl.run and builtins).
PERMANENT_ERRORS = ("ValueError", "ConfigMismatchError", "RunExistsError", "TypeError")


class SweepError(RunError):
    """A sweep cannot run as asked: its directory holds another sweep, is in use, or an engine is missing."""


def _json_normal(obj: Any) -> Any:
    # The value as JSON reads it back (tuples -> lists), for comparisons with a stored file.
    return json.loads(json.dumps(obj))


def open_sweep(sweep_dir: str | os.PathLike, grid: Grid | None) -> tuple[Grid, list[Task]]:
    """Creates the sweep directory for ``grid``, or opens the one there; returns its grid and tasks.

    An existing directory must hold the same grid (a restart); ``grid=None`` opens whatever it
    holds. The stored tasks are used as they are, so a restart resumes every run with the config it
    was started with.
    """
    sweep_dir = Path(sweep_dir)
    if (sweep_dir / SWEEP_FILE).exists():
        stored_grid, tasks = read_sweep(sweep_dir)
        if grid is not None and _json_normal(grid.to_dict()) != _json_normal(stored_grid.to_dict()):
            raise SweepError(
                f"sweep_dir: {str(sweep_dir)!r} holds another sweep "
                f"({json.dumps(stored_grid.to_dict(), sort_keys=True)}); "
                "give another --out, or --resume it as it is"
            )
        return stored_grid, tasks
    if grid is None:
        raise FileNotFoundError(f"sweep_dir: {str(sweep_dir)!r} is not a pcrl sweep directory (no {SWEEP_FILE})")
    tasks = expand(grid)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    pio.atomic_write_json(
        sweep_dir / SWEEP_FILE,
        {"version": SWEEP_VERSION, "grid": grid.to_dict(), "tasks": [t.to_dict() for t in tasks]},
    )
    return grid, tasks


# ---- one task, in a worker ------------------------------------------------------------------------


@contextlib.contextmanager
def _output_to(path: Path) -> Iterator[None]:
    # Sends this process's stdout and stderr (file descriptors too, for native output) to a file, then back.
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for f in (fd, *saved):
            os.close(f)


def run_task(task: dict[str, Any], sweep_dir: str, attempt: int, plots: bool = False) -> dict[str, Any]:
    """Runs (or resumes) one task in this process and returns its outcome; what the workers call.

    The run's output goes to the task's log, after a header line naming the attempt, the pid and
    the host. The outcome is ``{"ok": True, "metrics", "seconds", "host", "resumed"}`` or ``{"ok":
    False, "error", "retryable", "seconds", "host"}``; exceptions never escape.
    """
    name = task["name"]
    run_dir = run_dir_of(sweep_dir, name)
    host = socket.gethostname()
    start = time.perf_counter()
    with _output_to(log_path_of(sweep_dir, name)):
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        print(f"==== {stamp} task {name}: attempt {attempt}, pid {os.getpid()} on {host}", flush=True)
        resumed = (run_dir / pio.CHECKPOINT_FILE).exists()
        if resumed:
            print(f"resuming from {run_dir / pio.CHECKPOINT_FILE}", flush=True)
        try:
            from pcrl.config import RunConfig
            from pcrl.run import train

            result = train(RunConfig.from_dict(task["config"]), run_dir, resume=True, plots=plots, progress=False)
            seconds = time.perf_counter() - start
            print(
                f"finished in {seconds:.1f} s: {result.total_steps} env steps, {result.total_updates} updates; "
                f"metrics {json.dumps(result.metrics, sort_keys=True)}",
                flush=True,
            )
            return {"ok": True, "metrics": result.metrics, "seconds": seconds, "host": host, "resumed": resumed}
        except Exception as error:  # noqa: BLE001  (every failure becomes the task's outcome)
            traceback.print_exc()
            sys.stderr.flush()
            message = f"{type(error).__name__}: {error}".splitlines()[0][:2000]
            return {
                "ok": False,
                "error": message,
                "retryable": type(error).__name__ not in PERMANENT_ERRORS,
                "seconds": time.perf_counter() - start,
                "host": host,
            }


def _die_with_parent(parent_pid: int) -> None:
    # Linux: the kernel kills this process when the sweep process dies, so no orphan keeps a run locked.
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:
        os._exit(1)


def _pool_main(conn: Any, parent_pid: int) -> None:
    # A pool worker: runs the task attempts the sweep sends until it sends None.
    _die_with_parent(parent_pid)
    while True:
        job = conn.recv()
        if job is None:
            break
        task, sweep_dir, attempt, plots = job
        conn.send(run_task(task, sweep_dir, attempt, plots))
    conn.close()


def _ray_main(task: dict[str, Any], sweep_dir: str, attempt: int, plots: bool) -> dict[str, Any]:
    # The entry of a Ray task (a plain function made remote by the Ray engine).
    return run_task(task, sweep_dir, attempt, plots)


# ---- engines --------------------------------------------------------------------------------------


@contextlib.contextmanager
def _environment(**values: str) -> Iterator[None]:
    # Sets environment variables for what starts inside the block (a spawned process inherits them).
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in old.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _crash_outcome(message: str) -> dict[str, Any]:
    # The outcome of an attempt whose worker died before it could report.
    return {"ok": False, "error": message, "retryable": True, "seconds": float("nan"), "host": None}


class _Worker:
    """One pool worker process and its pipe, and the task it is running (None when idle)."""

    def __init__(self, ctx: Any, threads: int):
        self.conn, child = ctx.Pipe(duplex=True)
        self.threads = threads
        self.task: str | None = None
        self.proc = ctx.Process(target=_pool_main, name="pcrl-sweep worker", daemon=True, args=(child, os.getpid()))
        # The OpenMP runtime reads OMP_NUM_THREADS when it loads, so the process gets it at birth.
        with _environment(OMP_NUM_THREADS=str(threads)):
            self.proc.start()
        child.close()

    def stop(self, kill: bool) -> None:
        """Ends the process: asks it to finish (idle) or kills it."""
        if not kill and self.proc.is_alive():
            with contextlib.suppress(OSError, BrokenPipeError):
                self.conn.send(None)
            self.proc.join(10)
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join()
        self.conn.close()


class PoolEngine:
    """A local pool of at most ``workers`` worker processes (spawn context), each running one task at a time.

    A worker runs task after task, so torch is imported once per worker, not once per task; a
    worker that dies takes only its current task with it (reported as a failed attempt) and a new
    one takes its place.
    """

    def __init__(self, workers: int):
        import multiprocessing

        if workers < 1:
            raise ValueError(f"workers: expected >= 1, got {workers}")
        self.capacity = workers
        self.description = f"a local process pool of {workers} worker(s)"
        self._ctx = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []

    def submit(self, task: Task, sweep_dir: Path, attempt: int, plots: bool) -> None:
        """Sends one attempt of ``task`` to an idle worker of its thread count (started if need be)."""
        # An idle worker that died (killed from outside) is replaced.
        for w in [w for w in self._workers if w.task is None and not w.proc.is_alive()]:
            w.stop(kill=True)
            self._workers.remove(w)
        idle = [w for w in self._workers if w.task is None]
        worker = next((w for w in idle if w.threads == task.threads), None)
        if worker is None:
            if len(self._workers) >= self.capacity and idle:
                # An idle worker of another thread count makes room.
                idle[0].stop(kill=False)
                self._workers.remove(idle[0])
            worker = _Worker(self._ctx, task.threads)
            self._workers.append(worker)
        job = (task.to_dict(), str(sweep_dir), attempt, plots)
        try:
            worker.conn.send(job)
        except (BrokenPipeError, ConnectionResetError, OSError):
            # It died just now: a fresh worker takes the job.
            worker.stop(kill=True)
            self._workers.remove(worker)
            worker = _Worker(self._ctx, task.threads)
            self._workers.append(worker)
            worker.conn.send(job)
        worker.task = task.name

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        """The attempts that ended within ``timeout`` seconds: (task name, outcome)."""
        from multiprocessing.connection import wait

        busy = [w for w in self._workers if w.task is not None]
        if not busy:
            time.sleep(timeout)
            return []
        handles: dict[Any, _Worker] = {}
        for w in busy:
            handles[w.conn] = w
            handles[w.proc.sentinel] = w
        ended = {id(handles[h]): handles[h] for h in wait(list(handles), timeout)}
        out = []
        for w in ended.values():
            name, outcome = w.task, None
            try:
                if w.conn.poll():
                    outcome = w.conn.recv()
            except (EOFError, OSError):
                outcome = None
            w.task = None
            if outcome is None:
                # The worker died mid-task: report the attempt as failed and drop the worker.
                w.proc.join(10)
                code = w.proc.exitcode
                how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
                outcome = _crash_outcome(
                    f"WorkerDied: the worker process (pid {w.proc.pid}) ended without a result ({how})"
                )
                w.stop(kill=True)
                self._workers.remove(w)
            out.append((name, outcome))
        return out

    def running(self) -> list[str]:
        """Names of the tasks in flight."""
        return [w.task for w in self._workers if w.task is not None]

    def close(self) -> None:
        """Stops every worker; those still running a task are killed (their runs resume from their checkpoints)."""
        for w in self._workers:
            w.stop(kill=w.task is not None)
        self._workers.clear()


def import_ray() -> Any:
    """The ray module; SweepError naming the extra when it is not installed."""
    try:
        import ray
    except ImportError as error:
        raise SweepError(
            f"ray: Ray is not installed ({error}); install the extra: pip install 'pcrl[ray]' "
            "(or pip install 'ray>=2.9')"
        ) from None
    return ray


class RayEngine:
    """Ray: a local instance (``address="local"``, ``num_cpus=workers``) or a cluster (an address or ``auto``).

    At most ``workers`` tasks are in flight (default: the cluster's CPUs over a task's), so that
    the progress line knows which are running; each asks Ray for its threads as CPUs.
    """

    def __init__(self, address: str, workers: int | None):
        ray = import_ray()
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            if address == "local":
                ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = workers or max(1, cpus)
        where = "a local Ray" if address == "local" else f"the Ray cluster at {address}"
        self.description = f"{where} ({cpus} CPUs, up to {self.capacity} task(s) at a time)"
        self._remote = ray.remote(_ray_main)
        self._refs: dict[Any, str] = {}

    def submit(self, task: Task, sweep_dir: Path, attempt: int, plots: bool) -> None:
        """Submits one attempt of ``task``; Ray retries nothing itself (the sweep does)."""
        threads = task.threads
        ref = self._remote.options(
            num_cpus=threads,
            max_retries=0,
            retry_exceptions=False,
            name=f"pcrl-sweep:{task.name}",
            runtime_env={"env_vars": {"OMP_NUM_THREADS": str(threads)}},
        ).remote(task.to_dict(), str(sweep_dir), attempt, plots)
        self._refs[ref] = task.name

    def wait(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        """The attempts that ended within ``timeout`` seconds: (task name, outcome)."""
        ray = self._ray
        if not self._refs:
            time.sleep(timeout)
            return []
        ready, _ = ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        if ready:
            ready, _ = ray.wait(list(self._refs), num_returns=len(self._refs), timeout=0)
        out = []
        for ref in ready:
            name = self._refs.pop(ref)
            try:
                outcome = ray.get(ref)
            except ray.exceptions.RayError as error:
                # A dead worker or a lost node: the task's own exceptions never reach here.
                first = str(error).strip().splitlines()[0] if str(error).strip() else ""
                outcome = _crash_outcome(f"{type(error).__name__}: {first}"[:2000])
            out.append((name, outcome))
        return out

    def running(self) -> list[str]:
        """Names of the tasks in flight."""
        return list(self._refs.values())

    def close(self) -> None:
        """Cancels the tasks in flight and stops the local Ray this engine started."""
        for ref in list(self._refs):
            with contextlib.suppress(Exception):
                self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._started:
            self._ray.shutdown()


# ---- the sweep ------------------------------------------------------------------------------------


@dataclass
class SweepResult:
    """What ``run_sweep`` did: every task's final state."""

    sweep_dir: Path
    """The sweep directory."""
    status: dict[str, dict[str, Any]]
    """Task name -> its state (``status``: done or failed; attempts, error, seconds, log)."""
    skipped: list[str]
    """Tasks that had finished before this start (not run again)."""

    @property
    def done(self) -> list[str]:
        """Tasks whose run finished."""
        return [n for n, s in self.status.items() if s["status"] == "done"]

    @property
    def failed(self) -> list[str]:
        """Tasks recorded as failed."""
        return [n for n, s in self.status.items() if s["status"] == "failed"]

    @property
    def ok(self) -> bool:
        """Whether every task finished."""
        return not self.failed


def _clock(seconds: float) -> str:
    # h:mm:ss
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class _Progress:
    """The sweep's progress line: done / running / failed / left and an estimated time to the end."""

    def __init__(self, total: int, capacity: int, write: Callable[[str], None]):
        self.total = total
        self.capacity = capacity
        self.write = write
        self.start = time.monotonic()
        self.durations: list[float] = []
        self.last = 0.0

    def eta(self, left: int, running_since: Sequence[float]) -> str:
        """The estimated time to the end: the mean task time of this start over the remaining work."""
        if not self.durations:
            return "ETA after the first task"
        mean = sum(self.durations) / len(self.durations)
        now = time.monotonic()
        work = left * mean + sum(max(mean - (now - t), 0.05 * mean) for t in running_since)
        lanes = max(1, min(self.capacity, left + len(running_since)))
        return f"ETA {_clock(work / lanes)}"

    def line(self, status: dict[str, dict[str, Any]], running_since: Sequence[float], event: str = "") -> None:
        """Writes one progress line, with the event that caused it."""
        counts = {s: sum(1 for v in status.values() if v["status"] == s) for s in ("done", "failed", "running")}
        left = self.total - counts["done"] - counts["failed"] - counts["running"]
        text = (
            f"[sweep {_clock(time.monotonic() - self.start)}] {counts['done']}/{self.total} done, "
            f"{counts['running']} running, {counts['failed']} failed, {left} left; {self.eta(left, running_since)}"
        )
        self.write(text + (f" | {event}" if event else ""))
        self.last = time.monotonic()


def _default_write(text: str) -> None:
    print(text, flush=True)


def run_sweep(
    sweep_dir: str | os.PathLike,
    grid: Grid | None = None,
    *,
    workers: int | None = None,
    retries: int = 2,
    ray: str | None = None,
    plots: bool = False,
    heartbeat: float = 60.0,
    write: Callable[[str], None] = _default_write,
) -> SweepResult:
    """Runs a sweep (or what is left of it) and returns every task's final state.

    Args:
        sweep_dir: the sweep directory (created for ``grid``, or the one a previous start made).
        grid: the grid; None continues the sweep stored in ``sweep_dir``.
        workers: tasks at a time (default: the CPUs of this machine, or of the Ray cluster).
        retries: attempts after the first for a task that fails (an exception, a dead worker).
        ray: None for the local process pool; ``"local"`` starts a local Ray, an address (or
            ``"auto"``) joins a Ray cluster.
        plots: draw each run's figures (off by default: the report draws the sweep's).
        heartbeat: seconds between progress lines when nothing happens.
        write: where progress lines go (default: stdout).

    The pool starts its workers with the spawn method, which imports the calling script's main
    module in each worker: a script that calls ``run_sweep`` must do so under
    ``if __name__ == "__main__":`` (the ``pcrl`` command does).

    Raises:
        SweepError: the directory holds another sweep or another sweep process drives it, or Ray
            is asked for and not installed.
        ValueError: a bad grid or option (the message names it).
    """
    if retries < 0:
        raise ValueError(f"retries: expected >= 0, got {retries}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers: expected >= 1, got {workers}")
    sweep_dir = Path(sweep_dir).absolute()
    if ray is not None:
        import_ray()
    lock = pio.RunLock(sweep_dir)
    try:
        lock.acquire()
    except pio.RunLockedError:
        raise SweepError(
            f"sweep_dir: {str(sweep_dir)!r} is driven by another pcrl sweep process; wait for it or stop it"
        ) from None
    try:
        _, tasks = open_sweep(sweep_dir, grid)
        return _drive(
            sweep_dir, tasks, workers=workers, retries=retries, ray=ray, plots=plots, heartbeat=heartbeat, write=write
        )
    finally:
        lock.release()


def _drive(
    sweep_dir: Path,
    tasks: list[Task],
    *,
    workers: int | None,
    retries: int,
    ray: str | None,
    plots: bool,
    heartbeat: float,
    write: Callable[[str], None],
) -> SweepResult:
    # The scheduler: skip finished runs, fail invalid ones, run the rest on the engine with retries.
    by_name = {t.name: t for t in tasks}
    status: dict[str, dict[str, Any]] = {}
    previous = read_status(sweep_dir)
    skipped: list[str] = []
    pending: list[tuple[str, float]] = []
    for task in tasks:
        log = str(log_path_of(sweep_dir, task.name).relative_to(sweep_dir))
        if (run_dir_of(sweep_dir, task.name) / RESULT_FILE).exists():
            old = previous.get(task.name, {})
            status[task.name] = {
                "status": "done",
                "attempts": old.get("attempts", 0),
                "seconds": old.get("seconds"),
                "host": old.get("host"),
                "error": None,
                "log": log,
            }
            skipped.append(task.name)
        elif task.error is not None:
            status[task.name] = {
                "status": "failed",
                "attempts": 0,
                "seconds": 0.0,
                "host": None,
                "error": task.error,
                "log": log,
            }
            path = log_path_of(sweep_dir, task.name)
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "a") as f:
                f.write(
                    f"==== {time.strftime('%Y-%m-%d %H:%M:%S')} task {task.name}: not started, its settings are "
                    f"invalid: {task.error}\n"
                )
        else:
            status[task.name] = {
                "status": "pending",
                "attempts": 0,
                "seconds": None,
                "host": None,
                "error": None,
                "log": log,
            }
            pending.append((task.name, 0.0))

    def save() -> None:
        pio.atomic_write_json(sweep_dir / STATUS_FILE, {"version": SWEEP_VERSION, "tasks": status})

    save()
    if not pending:
        write(
            f"sweep {sweep_dir}: nothing to run ({len(skipped)} finished earlier, {len(tasks) - len(skipped)} failed)"
        )
        return SweepResult(sweep_dir, status, skipped)
    engine: Any = RayEngine(ray, workers) if ray is not None else PoolEngine(workers or os.cpu_count() or 1)
    write(
        f"sweep {sweep_dir}: {len(tasks)} tasks on {engine.description}; {len(skipped)} finished earlier, "
        f"{sum(1 for s in status.values() if s['status'] == 'failed')} with invalid settings, {len(pending)} to run "
        f"(up to {retries} retries each)"
    )
    progress = _Progress(len(tasks), engine.capacity, write)
    started_at: dict[str, float] = {}
    interrupted: list[int] = []
    old_handler = None
    if hasattr(signal, "SIGTERM") and _in_main_thread():

        def on_term(signum: int, frame: Any) -> None:
            interrupted.append(signum)
            raise KeyboardInterrupt

        old_handler = signal.signal(signal.SIGTERM, on_term)
    try:
        while pending or engine.running():
            # Fill the free lanes with tasks whose retry delay has passed.
            now = time.monotonic()
            while len(engine.running()) < engine.capacity:
                ready = [i for i, (_, not_before) in enumerate(pending) if not_before <= now]
                if not ready:
                    break
                name, _ = pending.pop(ready[0])
                state = status[name]
                state["attempts"] += 1
                state["status"] = "running"
                engine.submit(by_name[name], sweep_dir, state["attempts"], plots)
                started_at[name] = time.monotonic()
                save()
                progress.line(status, list(started_at.values()), f"started {name} (attempt {state['attempts']})")
            timeout = min(heartbeat, 1.0) if pending and len(engine.running()) < engine.capacity else heartbeat
            for name, outcome in engine.wait(timeout):
                started_at.pop(name, None)
                state = status[name]
                state["seconds"] = outcome.get("seconds")
                state["host"] = outcome.get("host")
                run_dir = run_dir_of(sweep_dir, name)
                if outcome["ok"] and not (run_dir / RESULT_FILE).exists():
                    outcome = {
                        "ok": False,
                        "retryable": False,
                        "error": (
                            f"SharedStorage: the task finished on host {outcome.get('host')} "
                            f"but {run_dir / RESULT_FILE} "
                            "is not visible to the sweep process; the sweep directory must be on storage every node "
                            "shares at the same path"
                        ),
                    }
                if outcome["ok"]:
                    state["status"], state["error"] = "done", None
                    if isinstance(outcome.get("seconds"), float) and math.isfinite(outcome["seconds"]):
                        progress.durations.append(outcome["seconds"])
                    event = f"done {name} in {outcome['seconds']:.1f} s"
                    if outcome.get("resumed"):
                        event += " (resumed from its checkpoint)"
                elif outcome.get("retryable") and state["attempts"] <= retries:
                    state["status"], state["error"] = "pending", outcome["error"]
                    pending.insert(0, (name, time.monotonic() + min(2.0 * state["attempts"], 30.0)))
                    event = f"retrying {name} after attempt {state['attempts']} failed: {outcome['error']}"
                else:
                    state["status"], state["error"] = "failed", outcome["error"]
                    event = (
                        f"FAILED {name} after {state['attempts']} attempt(s): {outcome['error']} "
                        f"(log: {sweep_dir / state['log']})"
                    )
                save()
                progress.line(status, list(started_at.values()), event)
            if time.monotonic() - progress.last >= heartbeat:
                progress.line(status, list(started_at.values()))
    except KeyboardInterrupt:
        for name in engine.running():
            status[name]["status"] = "pending"
        save()
        write(f"sweep {sweep_dir}: stopped; the same command (or pcrl sweep --resume DIR) continues it")
        raise
    finally:
        engine.close()
        if old_handler is not None:
            signal.signal(signal.SIGTERM, old_handler)
    save()
    result = SweepResult(sweep_dir, status, skipped)
    write(
        f"sweep {sweep_dir}: {len(result.done)}/{len(tasks)} done ({len(skipped)} earlier), "
        f"{len(result.failed)} failed" + (f": {', '.join(result.failed)}" if result.failed else "")
    )
    return result


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


__all__ = [
    "SWEEP_VERSION",
    "SWEEP_FILE",
    "STATUS_FILE",
    "RUNS_DIR",
    "LOGS_DIR",
    "REPORT_DIR",
    "NAME_SETTINGS",
    "FIXED_SETTINGS",
    "TOML_KEYS",
    "PERMANENT_ERRORS",
    "SweepError",
    "parse_values",
    "Grid",
    "PLURAL_FLAGS",
    "add_sweep_arguments",
    "settings_from_args",
    "read_toml",
    "Task",
    "expand",
    "read_sweep",
    "read_status",
    "open_sweep",
    "run_dir_of",
    "log_path_of",
    "run_task",
    "PoolEngine",
    "RayEngine",
    "import_ray",
    "SweepResult",
    "run_sweep",
    "write_report",
]
