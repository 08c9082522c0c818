"""A crash-isolated pool of worker processes, shared by dataset generation and evaluation.

A *worker* is a picklable object with ``setup()`` (called once in its process, e.g. to
open an env), ``run(job) -> dict`` and ``close()``. ``run`` returns a result dict whose
``"status"`` is ``"crashed"`` when it caught an unexpected exception; the pool then
closes and re-opens the worker so the next job starts clean. A process that dies
outright (segfault, kill -9, OOM) is replaced and its job reported as crashed: the run
goes on. :func:`run_local` spawns processes here; :func:`run_ray` runs the same workers
as Ray actors (Ray is an optional extra).
"""

from __future__ import annotations

import os
import signal
import sys
import time
import traceback
from collections import deque


def error_text(e: BaseException) -> str:
    """``Type: message (file.py:line in function)`` of the innermost frame."""
    from pathlib import Path
    tb = traceback.extract_tb(e.__traceback__)
    where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name})" if tb else ""
    return f"{type(e).__name__}: {e}{where}"


def timed_run(worker, job, setup_s: float = 0.0) -> dict:
    """``worker.run(job)`` with ``result["timing"]``: ``run_s`` (this job) and ``setup_s``
    (the worker's set-up, when this job paid for it)."""
    t = time.perf_counter()
    result = worker.run(job)
    result.setdefault("timing", {}).update(setup_s=setup_s, run_s=time.perf_counter() - t)
    return result


def _set_pdeathsig() -> None:
    """Die with the parent (Linux): a killed generation leaves no worker writing."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _worker_main(conn, worker, parent_pid: int) -> None:
    _set_pdeathsig()
    if os.getppid() != parent_pid:
        os._exit(0)
    try:
        import cv2
        cv2.setNumThreads(1)
    except ImportError:
        pass
    ready = False
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            break
        if job is None:
            break
        setup_s = 0.0
        try:
            if not ready:
                t = time.perf_counter()
                worker.setup()
                setup_s = time.perf_counter() - t
                ready = True
        except Exception as e:
            result = {"status": "crashed", "error": error_text(e),
                      "traceback": traceback.format_exc(), "setup": True}
        else:
            result = timed_run(worker, job, setup_s)
        if result["status"] == "crashed":
            try:  # start from a clean env after an unexpected exception
                worker.close()
            except Exception:
                pass
            ready = False
        try:
            conn.send(result)
        except (BrokenPipeError, OSError):
            break
    try:
        worker.close()
    except Exception:
        pass


def _signal_name(code: int | None) -> str:
    if code is None:
        return "unknown"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _note_startup(result: dict, since_spawn: float) -> None:
    """A process's first result: ``timing.startup_s`` is what it spent before its first
    job (interpreter start, imports, ``setup``), i.e. spawn-to-result minus ``run_s``."""
    timing = result.setdefault("timing", {})
    timing["startup_s"] = max(0.0, since_spawn - timing.get("run_s", 0.0))


def run_local(jobs: list, worker, workers: int, on_result, on_death=None) -> None:
    """Run ``worker.run(job)`` for every job in ``workers`` spawned processes (0: here);
    ``on_result(job, result)`` in this process as results arrive. A process that dies
    mid-job yields a ``crashed`` result and a fresh process; ``on_death(job, pid)`` lets
    the caller clean up after it."""
    if workers == 0:
        _run_inline(jobs, worker, on_result)
        return
    pool = _LocalPool(worker, jobs, on_result, on_death)
    try:
        pool.run(workers)
    finally:
        pool.shutdown()


def _run_inline(jobs: list, worker, on_result) -> None:
    """Every job in this process (no crash isolation), the worker re-opened after a crash."""
    t = time.perf_counter()
    worker.setup()
    setup_s = time.perf_counter() - t
    try:
        for job in jobs:
            result = timed_run(worker, job, setup_s)
            setup_s = 0.0
            if result["status"] == "crashed":
                worker.close()
                worker.setup()
            on_result(job, result)
    finally:
        worker.close()


class _LocalPool:
    """Spawned worker processes, each fed one job at a time over a pipe."""

    def __init__(self, worker, jobs: list, on_result, on_death):
        import multiprocessing as mp
        self.ctx = mp.get_context("spawn")
        self.worker, self.on_result, self.on_death = worker, on_result, on_death
        self.queue = deque(jobs)
        self.idle: list = []
        self.busy: dict = {}  # conn -> job
        self.procs: dict = {}  # conn -> proc
        self.spawned: dict = {}  # conn -> spawn time, until its first result

    def spawn(self):
        parent, child = self.ctx.Pipe()
        self.spawned[parent] = time.perf_counter()
        proc = self.ctx.Process(target=_worker_main, args=(child, self.worker, os.getpid()),
                                daemon=True, name="ecl-worker")
        proc.start()
        child.close()
        self.procs[parent] = proc
        return parent

    def retire(self, conn):
        proc = self.procs.pop(conn)
        conn.close()
        proc.join(timeout=5)
        return proc

    def run(self, workers: int) -> None:
        from multiprocessing.connection import wait

        for _ in range(min(workers, len(self.queue))):
            self.idle.append(self.spawn())
        while self.queue or self.busy:
            self._dispatch()
            if not self.busy:
                break
            ready = wait(list(self.busy) + [self.procs[c].sentinel for c in self.busy])
            for conn in list(self.busy):
                self._collect(conn, ready)

    def _dispatch(self) -> None:
        """A job to every idle process (a process whose pipe broke is replaced)."""
        while self.idle and self.queue:
            conn = self.idle.pop()
            job = self.queue.popleft()
            try:
                conn.send(job)
            except (BrokenPipeError, OSError):
                self.queue.appendleft(job)
                self.retire(conn)
                self.idle.append(self.spawn())
                continue
            self.busy[conn] = job

    def _collect(self, conn, ready) -> None:
        """The result of a busy process if it is ready, or a crash if it died."""
        proc = self.procs[conn]
        if conn in ready:
            try:
                result = conn.recv()
            except (EOFError, OSError):
                result = None
        elif proc.sentinel in ready and not conn.poll():
            result = None
        else:
            return
        job = self.busy.pop(conn)
        if result is not None and conn in self.spawned:
            _note_startup(result, time.perf_counter() - self.spawned.pop(conn))
        if result is None:  # the worker died mid-episode
            self._died(conn, job)
            return
        if result.get("status") == "crashed" and result.get("setup"):
            self.on_result(job, result)
            raise RuntimeError("a worker process could not start:\n"
                               + result.get("traceback", result.get("error", "")))
        self.on_result(job, result)
        if self.queue:
            self.idle.append(conn)
        else:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self.retire(conn)

    def _died(self, conn, job) -> None:
        pid = self.procs[conn].pid
        proc = self.retire(conn)
        if self.on_death is not None:
            self.on_death(job, pid)
        self.on_result(job, {"status": "crashed", "rejections": [],
                             "error": f"worker process died ({_signal_name(proc.exitcode)})"})
        if self.queue:
            self.idle.append(self.spawn())

    def shutdown(self) -> None:
        """Ask every process to stop; kill what does not."""
        for conn in list(self.procs):
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for conn in list(self.procs):
            proc = self.procs[conn]
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
            self.retire(conn)


class _RayWorker:
    def __init__(self, worker):
        self.worker = worker
        self.worker.setup()

    def run(self, job) -> dict:
        result = self.worker.run(job)
        if result["status"] == "crashed":
            self.worker.close()
            self.worker.setup()
        return result


def import_ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError("executor='ray' needs Ray, an optional extra that is not installed: "
                           "pip install 'ecl-sim[ray]' (or use executor='local')") from None
    return ray


def run_ray(jobs: list, worker, workers: int, on_result) -> None:
    """:func:`run_local` on a Ray cluster: one actor per worker, re-created if it dies."""
    ray = import_ray()
    if not ray.is_initialized():
        ray.init(ignore_reinit_error=True, log_to_driver=False)
    actor_cls = ray.remote(num_cpus=1)(_RayWorker)
    queue = deque(jobs)
    actors = [actor_cls.remote(worker) for _ in range(max(1, min(workers, len(jobs))))]
    inflight: dict = {}
    try:
        while queue or inflight:
            while actors and queue:
                actor = actors.pop()
                job = queue.popleft()
                inflight[actor.run.remote(job)] = (actor, job)
            done, _ = ray.wait(list(inflight), num_returns=1)
            for ref in done:
                actor, job = inflight.pop(ref)
                try:
                    result = ray.get(ref)
                    actors.append(actor)
                except ray.exceptions.RayActorError as e:
                    result = {"status": "crashed", "rejections": [],
                              "error": f"ray actor died: {e}"}
                    try:
                        ray.kill(actor)
                    except Exception:
                        pass
                    if queue:
                        actors.append(actor_cls.remote(worker))
                except ray.exceptions.RayTaskError as e:
                    result = {"status": "crashed", "rejections": [], "error": str(e)}
                    actors.append(actor)
                on_result(job, result)
    finally:
        for actor in actors + [a for a, _ in inflight.values()]:
            try:
                ray.kill(actor)
            except Exception:
                pass
