"""Running chunks of sweep cases: on threads over the compiled engine, or on Dask."""
from __future__ import annotations

import contextlib
import math
import os
import secrets
import signal
import sys
import threading
import time

from ..study.schema import ConfigError
from .._validate import Interrupt

from .spec import Sweep


STEP_COST_S = {"compiled": 1.1e-6, "python": 2.5e-4}


CASE_OVERHEAD_S = 1e-3


CHUNK_TARGET_S = 1.0


class Interrupted(Interrupt):
    """SIGTERM received (raised from the signal handler so ``finally`` blocks run)."""


# ---------------------------------------------------------------- running
def chunk_size(sw: Sweep, n_cases: int, workers: int) -> int:
    """Cases per chunk: about ``CHUNK_TARGET_S`` of work, and at least 4 chunks per worker.

    Parameters
    ----------
    sw : Sweep
    n_cases : int
        Cases left to run.
    workers : int
        Threads or Dask worker threads.

    Returns
    -------
    int
    """
    if sw.chunk_cases is not None:
        return sw.chunk_cases
    c = sw.cases[0].template
    per_case = c.sim.n_steps * STEP_COST_S[c.sim.engine] + CASE_OVERHEAD_S
    by_time = max(1, int(CHUNK_TARGET_S / per_case))
    return max(1, min(by_time, math.ceil(n_cases / (4 * max(1, workers)))))


def run_chunk(cases, keep=frozenset(), stop=None) -> list[dict]:
    """Run one chunk of cases serially (the unit of work of threads and Dask workers).

    Parameters
    ----------
    cases : list of CaseConfig
        Each named by its case id.
    keep : frozenset of str
        Ids whose time series to return.
    stop : threading.Event, optional
        Checked before each case and by the loops (each step of the reference
        loop, each call of a Python controller in the compiled one): once set,
        :class:`~spacerobot.sim.reference.Stopped` abandons the chunk.

    Returns
    -------
    list of dict
        ``{"id", "summary"}`` per case, plus ``"timeseries"`` (the table and
        its CSV header, :func:`~spacerobot.study.case.timeseries_columns`) for kept ids.
    """
    from ..study.case import result_columns, run_case, timeseries_table
    from ..sim.reference import Stopped

    out = []
    for c in cases:
        if stop is not None and stop.is_set():
            raise Stopped()
        # the plan check is reported in summary["plan_accel_within_limit"] instead of a warning
        r = run_case(c, warn=False, stop=stop, workspace=_workspace(c), plan_cache=_plan_cache())
        rec = {"id": c.name, "summary": r.summary}
        if c.name in keep:
            rec["timeseries"] = (timeseries_table(r.result, r.robot, r.planner),
                                 ",".join(result_columns(r.result, r.planner)))
        out.append(rec)
        del r
    return out


_LOCAL = threading.local()


def _workspace(case):
    """This thread's recording buffers for ``case`` (compiled engine), reused from case to case.

    A fresh 2.5 MB workspace per case costs its page faults (about a tenth
    of the paper case's loop); the result's arrays are views of it, used
    (summarized, or tabled for ``keep_timeseries``) before the next case.
    ``None`` for the reference loop or a chain the engine is not built for.
    """
    from ..model.params import RobotParams
    from ..sim import _engine

    if case.sim.engine != "compiled" or type(case.robot) is not RobotParams or not _engine.supported(case.robot.n_links):
        return None
    ws = getattr(_LOCAL, "workspace", None)
    if ws is None or ws.n_links != case.robot.n_links or ws.n_steps < case.sim.n_steps:
        ws = _LOCAL.workspace = _engine.Workspace(int(case.sim.n_steps), case.robot.n_links)
    return ws


def _plan_cache():
    """This thread's :class:`~spacerobot.sim.plan_cache.PlanCache`, kept from case to case and chunk to chunk.

    The cases of a study that vary only the plant, the law, the actuator, noise
    or disturbance share one plan; the compiled loop replays it (bit for bit)
    instead of planning it again.  Bounded by ``PLAN_CACHE_BYTES``.
    """
    from ..sim.plan_cache import PlanCache

    cache = getattr(_LOCAL, "plan_cache", None)
    if cache is None:
        cache = _LOCAL.plan_cache = PlanCache()
    return cache


def _workers_local() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


STOP_WAIT_S = 0.5


GIL_SWITCH_INTERVAL_S = 1e-4
"""``sys.setswitchinterval`` while a :class:`ThreadRunner` runs (CPython's default is 5 ms).

A thread whose compiled case has ended (the engine runs without the GIL)
waits for the GIL while another thread runs the Python of its case (summary,
next case's set-up); with the default interval it can wait up to 5 ms, idling
its core; the shorter interval hands the GIL over sooner, which measurably
shortens a many-case Monte Carlo of the paper case on 2 threads.  The
results do not depend on it (each case runs alone on its thread)."""


class ThreadRunner:
    """Chunks on daemon threads in this process (the default).

    Interruption (docs/guide/reliability.md): when :meth:`run` leaves early (SIGINT,
    SIGTERM, an error), it sets the stop flag, which the threads check before
    each chunk and each case and the loops check every step (the reference
    loop) or every call of a Python controller (the compiled loop).  It waits
    at most ``STOP_WAIT_S`` for them; a thread still busy (a controller
    call that itself takes long, or a compiled case with a built-in law) is a
    daemon and never holds up the exit.  Its chunk is abandoned and is run
    again by ``--resume``.
    """

    name = "threads"

    def __init__(self, threads: int | None = None):
        self.workers = threads or _workers_local()

    def run(self, chunks, keep, on_chunk) -> None:
        """Run ``chunks``; ``on_chunk(records)`` is called in this thread as each finishes.

        ``chunks`` are lists of :class:`~spacerobot.sweep.spec.SweepCase`; a
        thread builds the configs of the chunk it takes (lazy Monte Carlo
        samples), so only the chunks in flight hold configs.
        """
        import queue
        import threading

        from ..sim.reference import Stopped

        stop = threading.Event()
        todo = iter(list(chunks))
        take = threading.Lock()
        results = queue.SimpleQueue()

        def work():
            try:
                while not stop.is_set():
                    with take:
                        chunk = next(todo, None)
                    if chunk is None:
                        break
                    results.put((True, run_chunk([sc.case for sc in chunk], keep, stop)))
            except Stopped:
                pass
            except BaseException as exc:  # noqa: BLE001 - handed to the main thread, which raises it
                results.put((False, exc))
            finally:
                results.put(None)

        threads = [threading.Thread(target=work, name=f"spacerobot-sweep-{i}", daemon=True)
                   for i in range(self.workers)]
        interval = sys.getswitchinterval()
        sys.setswitchinterval(min(interval, GIL_SWITCH_INTERVAL_S))
        for t in threads:
            t.start()
        try:
            running = len(threads)
            while running:
                try:
                    item = results.get(timeout=0.1)  # a short wait, so a signal is handled at once
                except queue.Empty:
                    continue
                if item is None:
                    running -= 1
                elif item[0]:
                    on_chunk(item[1])
                else:
                    raise item[1]
        finally:
            stop.set()
            deadline = time.monotonic() + STOP_WAIT_S
            for t in threads:
                t.join(max(0.0, deadline - time.monotonic()))
            sys.setswitchinterval(interval)

    def close(self) -> None:
        """Nothing to release."""


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail at once, saying so, when nothing listens at a ``tcp://HOST:PORT`` scheduler address.

    Dask's own connect retries until its timeout and then says "Timed out";
    a refused TCP connection is known in a millisecond.  Other schemes are
    left to Dask.

    Raises
    ------
    ConfigError
        ``--scheduler ADDRESS: connection refused ...`` or the socket error.
    """
    import socket
    from urllib.parse import urlsplit

    if "://" in address and not address.startswith("tcp://"):
        return
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise ConfigError(f"--scheduler {address}: not a tcp://HOST:PORT address") from None
    if not host or port is None:
        raise ConfigError(f"--scheduler {address}: not a tcp://HOST:PORT address (the port is missing)")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except ConnectionRefusedError:
        raise ConfigError(f"--scheduler {address}: connection refused (nothing listens on {host} port {port}; "
                          "is the scheduler running?)") from None
    except OSError as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect: {exc.strerror or exc}") from None


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the block runs (in the main thread; elsewhere a no-op).

    Ctrl-C goes to the terminal's whole process group: a LocalCluster's
    worker processes would each die of it with a traceback on the shared
    stderr.  Processes started while SIGINT is ignored keep ignoring it
    (Python installs its handler only over the default), so the CLI alone
    takes the interrupt and closes the cluster; a Ctrl-C during the few
    seconds the cluster starts is lost.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


WORKER_LOGGING = {"DASK_LOGGING__DISTRIBUTED": "critical"}
"""The environment a LocalCluster's worker processes start with: their Dask loggers silent."""


@contextlib.contextmanager
def _quiet_workers():
    """:data:`WORKER_LOGGING` in ``os.environ`` while the block starts processes, then as it was.

    A worker process configures its loggers from the environment when it
    imports Dask; its lines (a cancelled task, a lost heartbeat as the cluster
    closes) would reach the CLI's stderr, which holds only spacerobot's own.
    """
    before = {k: os.environ.get(k) for k in WORKER_LOGGING}
    os.environ.update(WORKER_LOGGING)
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class DaskRunner:
    """Chunks on a Dask distributed scheduler: ``"local"`` starts a LocalCluster of processes."""

    def __init__(self, address: str, workers: int | None = None):
        import logging

        try:
            import distributed
        except ImportError:
            raise ConfigError("--scheduler: Dask is not installed; pip install 'spacerobot[dask]'") from None
        # lost workers and retries are the scheduler's business; keep the CLI's stderr to its own lines (the
        # event loop's loggers too: an interrupted wait logs tornado's callback errors as the client shuts down)
        for name in ("distributed", "tornado", "asyncio"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        self.cluster = None
        self.name = f"dask {address}"
        try:
            if address == "local":
                with _sigint_ignored(), _quiet_workers():  # Ctrl-C is the CLI's, which closes the workers
                    self.cluster = distributed.LocalCluster(
                        n_workers=workers or _workers_local(), threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None,
                    )
                self.client = distributed.Client(self.cluster)
            else:
                _probe(address)
                self.client = distributed.Client(address, timeout="10s")
        except ConfigError:
            self.close()
            raise
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise ConfigError(f"--scheduler {address}: cannot connect: {exc}") from None
        self.workers = max(1, sum(self.client.nthreads().values()))

    def run(self, chunks, keep, on_chunk) -> None:
        """Map the chunks, collect with ``as_completed``; lost workers' chunks are rerun by the scheduler."""
        from distributed import as_completed as dask_completed

        token = secrets.token_hex(4)
        chunks = [[sc.case for sc in chunk] for chunk in chunks]  # configs travel to the workers (all built here)
        futures = self.client.map(
            run_chunk, chunks, keep=keep, key=[f"spacerobot-sweep-{token}-{i}" for i in range(len(chunks))],
            pure=False, retries=2,
        )
        try:
            for f in dask_completed(futures):
                on_chunk(f.result())
                f.release()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Disconnect, and stop the LocalCluster if this runner started one."""
        for obj in (getattr(self, "client", None), self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001 - shutting down; nothing to report
                    pass
