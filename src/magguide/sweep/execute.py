"""Run a sweep: local process pool, or a dask.distributed cluster; stream, resume.

The cases still to do are cut into batches (many cases per task, so that the per-task
overhead is amortised); each batch runs on a worker and returns its result rows; the
parent writes every finished batch as one part file (atomically) and advances the
progress bar. The evaluator, which holds everything the cases share (the fixed controller
design, the parsed scenario, the base parameters), is sent to each worker once: as the
pool's initialiser argument, or scattered to every dask worker.

Backends:

- ``workers == 1``: in this process, no pool.
- local pool (default, all cores): processes started by a ``forkserver`` that has
  imported MagGuide once (``spawn`` where there is none); they ignore SIGINT (the parent
  handles Ctrl-C) and exit by themselves if the sweep's process dies.
- dask: ``scheduler="tcp://HOST:PORT"``, or, when neither a scheduler nor a number of
  workers is given, the address in dask's configuration (``scheduler-address``, e.g. the
  ``DASK_SCHEDULER_ADDRESS`` environment variable).

Nothing about the results depends on the backend, the number of workers or the batch
size: every case's values come from the spec and its index alone.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import pickle
import signal
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from ..errors import ConfigError
from ..validation import available_cores, check_number, check_path, check_type
from .cases import Evaluator, evaluate_batch, failed_batch, result_columns
from .spec import SweepSpec
from .store import (
    LOCK,
    MANIFEST,
    PARTS,
    ResultStore,
    folder_lock,
    read_manifest,
    write_manifest,
)

Outcome = tuple[list[int], dict[str, list[Any]] | None, str]
"""A finished task: its case indices, its result columns (``None`` if the worker running it
died) and why it was lost."""


@dataclass(frozen=True)
class SweepRun:
    """What one invocation of :func:`run_sweep` did.

    Attributes
    ----------
    directory : Path
        The sweep folder.
    n_cases : int
        Cases of the sweep.
    n_skipped : int
        Cases already finished before this run (resume).
    n_run : int
        Cases evaluated by this run.
    n_failed : int
        Failed cases among those run now.
    elapsed : float
        Wall time of the evaluation [s] (from the first submission to the last part).
    backend : str
        ``"serial"``, ``"local:N"`` or ``"dask:ADDRESS"``.
    complete : bool
        Whether every case of the sweep is recorded.
    """

    directory: Path
    n_cases: int
    n_skipped: int
    n_run: int
    n_failed: int
    elapsed: float
    backend: str
    complete: bool


@dataclass(frozen=True)
class Payload:
    """What every worker needs, sent once per worker."""

    evaluator: Any
    spec: SweepSpec

    def run(self, indices: Sequence[int]) -> dict[str, list[Any]]:
        """Evaluate one batch, with BLAS on one thread.

        The cases' matrices are small (the MIMO check's is 36 × 36): a multi-threaded BLAS
        only adds synchronisation, and with one worker per core its threads fight the other
        workers (measured: a 36 × 36 ``expm`` 2.3 ms with two OpenBLAS threads on a busy
        2-core machine, 0.06 ms with one).
        """
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            return evaluate_batch(self.evaluator, self.spec, indices)


def run_payload(payload: Payload, indices: Sequence[int]) -> dict[str, list[Any]]:
    """Task function of the dask backend."""
    return payload.run(indices)


def default_workers() -> int:
    """Cores available to this process (:func:`magguide.validation.available_cores`)."""
    return available_cores()


def auto_batch_size(n_pending: int, workers: int) -> int:
    """Cases per task: about 16 tasks per worker (a short tail when the last ones finish),
    between 1 and 100 cases (a part file every few seconds).

    Examples
    --------
    >>> auto_batch_size(10_000, 2), auto_batch_size(1000, 2), auto_batch_size(10, 2)
    (100, 31, 1)
    """
    return max(1, min(100, n_pending // max(1, 16 * workers)))


def batches_of(indices: Sequence[int], size: int) -> list[list[int]]:
    """Cut ``indices`` into consecutive batches of at most ``size``."""
    return [list(indices[k : k + size]) for k in range(0, len(indices), size)]


def pending_batches(n_cases: int, done: Iterable[int], size: int) -> Iterator[list[int]]:
    """The cases not in ``done``, in order, as consecutive batches of at most ``size``,
    generated lazily: memory does not grow with ``n_cases`` (a sweep of 10⁸ cases starts
    at once), only with the number of finished cases.

    Examples
    --------
    >>> list(pending_batches(7, {1, 2}, 2))
    [[0, 3], [4, 5], [6]]
    """
    skip = np.unique(np.fromiter(done, dtype=np.int64))
    batch: list[int] = []
    for start in range(0, n_cases, _SCAN):
        stop = min(start + _SCAN, n_cases)
        idx = np.arange(start, stop, dtype=np.int64)
        lo, hi = np.searchsorted(skip, [start, stop])
        if hi > lo:
            idx = np.setdiff1d(idx, skip[lo:hi], assume_unique=True)
        batch += idx.tolist()
        while len(batch) >= size:
            yield batch[:size]
            batch = batch[size:]
    if batch:
        yield batch


_SCAN = 1 << 16
"""Case indices examined at a time by :func:`pending_batches`."""

MAX_WORKERS_PER_CORE = 4
"""Local worker processes allowed per core (more only thrash)."""

DEFAULT_CONNECT_TIMEOUT = 5.0
"""Seconds to reach a dask scheduler before giving up (``--connect-timeout``)."""


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    evaluator: Evaluator | None = None,
    progress: bool = True,
    console: Console | None = None,
    connect_timeout: float | None = None,
) -> SweepRun:
    """Run (or resume) a sweep, streaming the results into ``out``.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    out : path
        Sweep folder (created; must be new or empty unless ``resume``).
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    scheduler : str, optional
        Address of a dask.distributed scheduler (``tcp://HOST:PORT``) to run on instead.
    resume : bool
        Continue the sweep recorded in ``out``: finished cases are kept, the rest run.
    evaluator : callable, optional
        ``evaluator(case) -> {metric: value}``; default: the simulation evaluator
        (:func:`magguide.sweep.evaluate.build_evaluator`). Must be picklable.
    progress : bool
        Show a progress bar with ETA.
    console : rich.console.Console, optional
        Where the progress bar goes (default: stderr).
    connect_timeout : float, optional
        Seconds to reach the dask scheduler (default :data:`DEFAULT_CONNECT_TIMEOUT`, 5).

    Returns
    -------
    SweepRun

    Raises
    ------
    ConfigError
        If ``out`` holds another sweep, or the backend cannot be reached (the scheduler's
        address is checked before anything is written, and a folder this call created is
        removed again when it fails before the first result).
    KeyboardInterrupt
        When interrupted; the finished batches are on disk and ``resume`` continues.

    Notes
    -----
    The local pool starts its workers from a fresh interpreter (``forkserver``), which
    imports the calling script's main module: in a script, call :func:`run_sweep` under
    ``if __name__ == "__main__":`` (as with any :mod:`multiprocessing` code).

    Examples
    --------
    >>> import tempfile
    >>> from magguide import SweepSpec, run_sweep
    >>> spec = SweepSpec.model_validate({
    ...     "scenario": "wall-impact", "duration": 0.3, "settle": 0.1,
    ...     "vary": {"car.mass": {"values": [800.0, 1000.0]}},
    ... })
    >>> run = run_sweep(spec, tempfile.mkdtemp(), workers=1, progress=False)
    >>> run.n_run, run.n_failed, run.complete
    (2, 0, True)
    """
    check_type(spec, SweepSpec, "spec", "a SweepSpec (load_sweep, sweep_from_dict)")
    out = check_path(out, "out")
    if workers is not None:
        check_type(workers, int, "--workers", "an integer")
        if workers < 1:
            raise ConfigError(f"--workers {workers}: must be at least 1")
        most = MAX_WORKERS_PER_CORE * default_workers()
        if workers > most:
            raise ConfigError(
                f"--workers {workers}: at most {most} ({MAX_WORKERS_PER_CORE} × the "
                f"{default_workers()} cores here; the cases are compute-bound)"
            )
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers and --scheduler: give one (the cluster brings its workers)")
    if scheduler is None and workers is None:
        scheduler = _configured_scheduler()
    if connect_timeout is None:
        connect_timeout = DEFAULT_CONNECT_TIMEOUT
    check_number(connect_timeout, "--connect-timeout", gt=0, le=3600, unit="s")
    if scheduler is not None:
        check_scheduler(scheduler)
    _check_folder(out, resume)
    created = not out.exists()
    try:
        with _cluster(scheduler, connect_timeout) as client:  # reached before any work
            if evaluator is None:
                from .evaluate import build_evaluator

                evaluator = build_evaluator(spec)
            columns = result_columns(spec, evaluator)
            manifest = _manifest(spec, columns, evaluator)
            console = console or Console(stderr=True)
            payload = Payload(evaluator, spec)
            with _backend(payload, workers, client, scheduler) as backend:
                return _run(
                    spec, out, manifest, columns, evaluator, backend, resume, console, progress
                )
    except KeyboardInterrupt:
        raise  # the finished batches stay for --resume
    except BaseException:
        if created:
            _remove_if_empty(out)
        raise


def _run(spec, out, manifest, columns, evaluator, backend, resume, console, progress) -> SweepRun:
    """The sweep on a connected backend: open the folder, run the pending batches."""
    with folder_lock(out):
        store = _open(out, manifest, columns, spec, resume)
        store.remove_temporaries()
        done = store.done_cases()
        n_pending = spec.n_cases - len(done)
        n_failed = n_written = 0
        t0 = time.perf_counter()
        warm_up = getattr(evaluator, "warm_up", None)
        if n_pending and callable(warm_up) and not isinstance(backend, _SerialBackend):
            warm_up()  # compile (or load) the kernels once here, not in every worker
        size = spec.batch_size or auto_batch_size(n_pending, backend.width)
        tasks = pending_batches(spec.n_cases, done, size)
        with _progress_bar(console, progress, spec.n_cases, len(done)) as bar:
            n_written, n_failed = _run_tasks(backend, tasks, evaluator, spec, store, bar)
        elapsed = time.perf_counter() - t0
        complete = len(done) + n_written == spec.n_cases
        if complete:
            store.finalize()
    return SweepRun(
        directory=out,
        n_cases=spec.n_cases,
        n_skipped=len(done),
        n_run=n_pending,
        n_failed=n_failed,
        elapsed=elapsed,
        backend=backend.name,
        complete=complete,
    )


def _run_tasks(
    backend, tasks: Iterable[list[int]], evaluator, spec, store, bar
) -> tuple[int, int]:
    """Run the batches until every case is recorded; return (cases written, failed).

    A batch lost with its worker (the process died) is halved and retried until the culprit
    is alone; a single case lost beside others is a suspect, run again alone at the end
    (one task at a time), and recorded as failed only if it is lost alone too.
    """
    n_written = n_failed = 0
    suspects: list[list[int]] = []  # single cases whose worker died: run each alone
    while tasks or suspects:
        alone = not tasks
        if alone:
            tasks, suspects = suspects, []
        retry: list[list[int]] = []
        for task, cols, lost in backend.map(tasks, window=1 if alone else None):
            if cols is None and len(task) > 1:
                half = (len(task) + 1) // 2
                retry += [task[:half], task[half:]]
                continue
            if cols is None and not alone:
                suspects.append(task)  # the culprit, or a case that ran beside it
                continue
            written, failed = _record(store, evaluator, spec, task, cols, lost)
            n_written += written
            n_failed += failed
            bar.advance(written, n_failed)
        tasks = retry
    return n_written, n_failed


def _record(store, evaluator, spec, task: list[int], cols, lost: str) -> tuple[int, int]:
    """Write one finished batch (a case lost alone as failed); return (written, failed)."""
    if cols is None:
        cols = failed_batch(evaluator, spec, task, f"worker crashed: {lost}")
    store.write_part(cols)
    return len(cols["case"]), sum(s != "ok" for s in cols["status"])


def _remove_if_empty(out: Path) -> None:
    """Remove a sweep folder this run created if it holds no result (a failed start)."""
    parts = out / PARTS
    if parts.is_dir() and any(parts.glob("part-*")):
        return
    for name in (MANIFEST, LOCK):
        (out / name).unlink(missing_ok=True)
    for folder in (parts, out):
        with contextlib.suppress(OSError):
            folder.rmdir()


def check_scheduler(address: str) -> None:
    """Refuse a scheduler address whose protocol dask.distributed does not know, at once.

    Raises
    ------
    ConfigError
        ``--scheduler foo://bar: unknown protocol 'foo' (dask.distributed knows: tcp, …)``.
    """
    check_type(address, str, "--scheduler", "an address such as tcp://HOST:8786")
    from distributed.comm.registry import backends

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address  # dask's default protocol
    known = sorted(backends)
    if scheme not in backends:
        raise ConfigError(
            f"--scheduler {address}: unknown protocol '{scheme}' "
            f"(dask.distributed knows: {', '.join(known)}; e.g. tcp://HOST:8786)"
        )
    if not rest.strip():
        raise ConfigError(f"--scheduler {address}: no host (e.g. tcp://HOST:8786)")
    if scheme in ("tcp", "tls"):  # HOST:PORT; dask's client would time out on anything else
        from distributed.comm.addressing import parse_host_port

        try:
            host, port = parse_host_port(rest)
        except ValueError:
            host, port = "", -1
        if not str(host).strip() or not 0 < port < 65536:
            raise ConfigError(
                f"--scheduler {address}: needs a host and a port in 1 … 65535 "
                "(e.g. tcp://HOST:8786)"
            )


def _configured_scheduler() -> str | None:
    import dask

    address = dask.config.get("scheduler-address", None)
    return str(address) if address else None


def _check_folder(out: Path, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    has_sweep = (out / MANIFEST).is_file()
    if has_sweep and not resume:
        raise ConfigError(
            f"--out {out}: already holds a sweep (pass --resume to continue it, or another --out)"
        )
    if not has_sweep and out.is_dir() and any(p.name != ".lock" for p in out.iterdir()):
        raise ConfigError(f"--out {out}: folder is not empty and holds no sweep")


def _manifest(spec: SweepSpec, columns, evaluator: Any) -> dict[str, Any]:
    from .. import __version__

    describe = getattr(evaluator, "describe", None)
    return {
        "magguide_version": __version__,
        "fingerprint": spec.fingerprint,
        "n_cases": spec.n_cases,
        "format": spec.format,
        "spec": spec.model_dump(mode="json"),
        "columns": [c.__dict__ for c in columns],
        "evaluator": describe() if callable(describe) else type(evaluator).__name__,
    }


def _open(out: Path, manifest: dict, columns, spec: SweepSpec, resume: bool) -> ResultStore:
    if resume and (out / MANIFEST).is_file():
        old = read_manifest(out)
        for key in ("fingerprint", "columns", "evaluator"):
            if old.get(key) != manifest[key]:
                raise ConfigError(
                    f"--resume: {out} holds a different sweep ({key} differs); "
                    "use the same spec and configuration, or another --out"
                )
    else:
        write_manifest(out, manifest)
    return ResultStore(out, columns, spec.format)


# -- progress ----------------------------------------------------------------------------


class _Bar:
    def __init__(self, progress: Progress | None, task: Any) -> None:
        self._progress = progress
        self._task = task

    def advance(self, n: int, n_failed: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, advance=n, failed=n_failed)


@contextlib.contextmanager
def _progress_bar(console: Console, enabled: bool, total: int, done: int) -> Iterator[_Bar]:
    if not enabled:
        yield _Bar(None, None)
        return
    progress = Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("cases, {task.fields[failed]} failed"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )
    with progress:
        task = progress.add_task("sweep", total=total, completed=done, failed=0)
        yield _Bar(progress, task)


# -- backends ----------------------------------------------------------------------------


@contextlib.contextmanager
def _cluster(address: str | None, timeout: float):
    """A dask client connected to ``address`` (closed on exit), or None without one."""
    if address is None:
        yield None
        return
    import dask
    from distributed import Client

    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
            client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as exc:
        msg = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ConfigError(
            f"--scheduler {address}: cannot connect within {timeout:g} s ({msg}); "
            "is the scheduler running? (--connect-timeout sets the wait)"
        ) from None
    try:
        yield client
    finally:
        client.close()


@contextlib.contextmanager
def _backend(payload: Payload, workers: int | None, client: Any, address: str | None):
    if client is not None:
        backend = _DaskBackend(client, payload, str(address))
        try:
            yield backend
        finally:
            backend.cancel_pending()
        return
    n = workers if workers is not None else default_workers()
    if n == 1:
        yield _SerialBackend(payload)
        return
    backend = _LocalBackend(payload, n)
    try:
        yield backend
    finally:
        backend.close()


class _SerialBackend:
    width = 1
    name = "serial"

    def __init__(self, payload: Payload) -> None:
        self.payload = payload

    def map(self, tasks: Iterable[list[int]], window: int | None = None) -> Iterator[Outcome]:
        for indices in tasks:
            yield indices, self.payload.run(indices), ""


_WORKER_PAYLOAD: Payload | None = None


def _init_worker(blob: bytes, main: int) -> None:
    global _WORKER_PAYLOAD
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_PAYLOAD = pickle.loads(blob)
    threading.Thread(target=_watch_parent, args=(main, os.getppid()), daemon=True).start()


WATCH_PERIOD = 0.5
"""Seconds between a worker's checks that the sweep's process still lives."""


def _watch_parent(main: int, parent: int) -> None:
    # a killed sweep cannot shut its pool down: its orphans end themselves within
    # WATCH_PERIOD (a killed process that its own parent has not reaped yet is a zombie,
    # which os.kill(pid, 0) still reaches: its state in /proc tells)
    started = process_start(main)
    while True:
        time.sleep(WATCH_PERIOD)
        if not process_alive(main, started) or os.getppid() != parent:
            os._exit(1)


def process_start(pid: int) -> int | None:
    """Start time of a process in clock ticks since boot (None where /proc has no entry)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return int(fh.read().rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def process_alive(pid: int, started: int | None = None) -> bool:
    """Whether process ``pid`` runs: it exists, is not a zombie and (given ``started``) is
    the same process, not a later one that reused its id."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:  # pragma: no cover - no /proc: os.kill is all there is
        return True
    if fields[0] in ("Z", "X"):
        return False
    return started is None or int(fields[19]) == started


def _pool_context():
    """``forkserver`` where available: the server imports MagGuide once and every worker
    (also those that replace a crashed one) starts as a cheap fork of it; else ``spawn``."""
    if "forkserver" not in multiprocessing.get_all_start_methods():  # pragma: no cover
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["magguide.sweep.evaluate", "magguide.sim.simulation"])
    return ctx


def _run_local(indices: list[int]) -> dict[str, list[Any]]:
    assert _WORKER_PAYLOAD is not None
    return _WORKER_PAYLOAD.run(indices)


class _LocalBackend:
    def __init__(self, payload: Payload, workers: int) -> None:
        self.width = workers
        self.name = f"local:{workers}"
        self._blob = pickle.dumps(payload)
        self.pool: ProcessPoolExecutor | None = self._start()
        self._clean = False

    def _start(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.width,
            mp_context=_pool_context(),
            initializer=_init_worker,
            initargs=(self._blob, os.getpid()),
        )

    def map(self, tasks: Iterable[list[int]], window: int | None = None) -> Iterator[Outcome]:
        """Run the tasks, a few per worker in flight (tasks are taken from the iterable as
        workers free up, so a lazy iterable is never materialised). A worker's death breaks
        the pool: the tasks it was running fail (the caller halves and retries them), a
        task the broken pool refused is carried to a new pool. ``window``: tasks in flight
        (default two per worker; 1 runs each task alone)."""
        self._clean = False
        todo = iter(tasks)
        carry: list[list[int]] = []
        pending: dict[Any, list[int]] = {}
        window = window or 2 * self.width
        while True:
            while len(pending) < window:
                task = carry.pop() if carry else next(todo, None)
                if task is None:
                    break
                if self.pool is None:  # first use, or after a broken pool
                    self.pool = self._start()
                try:
                    pending[self.pool.submit(_run_local, task)] = task
                except BrokenProcessPool:  # broke since the last wait: not run, carry on
                    carry.append(task)
                    break
            if not pending:
                if not carry:
                    break
                self._replace()
                continue
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in finished:
                task = pending.pop(fut)
                try:
                    yield task, fut.result(), ""
                except BrokenProcessPool as exc:
                    broken = True
                    yield task, None, " ".join(str(exc).split()) or "process died"
            if broken:  # every task of a broken pool fails; the rest go to a new pool
                for fut, task in list(pending.items()):
                    pending.pop(fut)
                    yield task, None, "process pool broken by another task's crash"
                self._replace()
        self._clean = True

    def _replace(self) -> None:
        """Drop a broken pool (its processes are ended); the next task starts a new one."""
        self.close()
        self.pool = None

    def close(self) -> None:
        if self.pool is None:
            return
        if self._clean:
            self.pool.shutdown(wait=True)
            return
        # interrupted or failed: do not wait for running batches, their cases are redone
        processes = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)


class _DaskBackend:
    def __init__(self, client: Any, payload: Payload, address: str) -> None:
        self.client = client
        self.name = f"dask:{address}"
        workers = client.scheduler_info().get("workers", {})
        self.width = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        self.payload = client.scatter(payload, broadcast=True, hash=False)
        self._futures: list[Any] = []

    def cancel_pending(self) -> None:
        """Cancel the tasks not finished (after an interruption)."""
        pending = [f for f in self._futures if not f.done()]
        if pending:
            with contextlib.suppress(Exception):
                self.client.cancel(pending)

    def map(self, tasks: Iterable[list[int]], window: int | None = None) -> Iterator[Outcome]:
        from distributed import KilledWorker, as_completed

        todo = iter(tasks)
        futures: dict[Any, list[int]] = {}

        def submit(n: int) -> list[Any]:
            new = []
            for task in itertools.islice(todo, n):
                fut = self.client.submit(run_payload, self.payload, task, pure=False)
                futures[fut] = task
                new.append(fut)
            self._futures = list(futures)
            return new

        done = as_completed(submit(window or 4 * self.width), loop=self.client.loop)
        for fut in done:
            task = futures.pop(fut)
            for new in submit(1):
                done.add(new)
            try:
                cols = fut.result()
            except KilledWorker as exc:  # the scheduler gave up after repeated worker deaths
                yield task, None, " ".join(str(exc).split())[:200] or "worker killed"
                continue
            except Exception as exc:  # not a case's failure (those are recorded): the cluster's
                msg = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
                raise ConfigError(
                    f"--scheduler: a task failed on the cluster ({msg}); is this version of "
                    "magguide installed on every worker?"
                ) from None
            yield task, cols, ""
