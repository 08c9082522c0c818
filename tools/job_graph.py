"""Run a graph of command lines in up to ``workers`` processes.

``ecl train all --workers 2`` trains independent modules side by side (on this
machine's two cores two processes run about twice as fast as one; torch threads do
not). Each job is a command line with the jobs it must wait for; it writes its output
to ``LOG_DIR/<name>.log``. While jobs run, one status line per interval shows each
running job's latest progress-bar text. A job that fails stops the graph: nothing new
is started, the running jobs finish (their checkpoints stay resumable), and the error
names the job, its exit status, its log and the log's last lines.
"""

from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Job:
    name: str
    command: list[str]
    after: tuple[str, ...] = ()  # names of the jobs that must finish first


@dataclass
class _Running:
    job: Job
    process: subprocess.Popen
    log: Path
    started: float = field(default_factory=time.time)


class JobFailed(RuntimeError):
    pass


def check_graph(jobs: list[Job]) -> None:
    """Refuse unknown or duplicate names and cycles, naming the culprit."""
    names = [j.name for j in jobs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"duplicate job names: {sorted(dup)}")
    for j in jobs:
        unknown = set(j.after) - set(names)
        if unknown:
            raise ValueError(f"job {j.name!r} waits for unknown jobs {sorted(unknown)}")
    done: set[str] = set()
    left = list(jobs)
    while left:
        ready = [j for j in left if set(j.after) <= done]
        if not ready:
            raise ValueError(f"jobs wait for each other in a cycle: {[j.name for j in left]}")
        done |= {j.name for j in ready}
        left = [j for j in left if j.name not in done]


def last_progress(log: Path, width: int = 70) -> str:
    """The latest line or progress-bar redraw at the end of ``log`` (tqdm writes '\\r')."""
    try:
        with open(log, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 4096))
            tail = f.read().decode("utf-8", "replace")
    except OSError:
        return ""
    parts = [p.strip() for p in tail.replace("\r", "\n").split("\n") if p.strip()]
    return parts[-1][:width] if parts else ""


def log_tail(log: Path, lines: int = 15) -> str:
    text = log.read_text(errors="replace").replace("\r", "\n") if log.exists() else ""
    return "\n".join([s for s in text.splitlines() if s.strip()][-lines:])


def run_graph(jobs: list[Job], workers: int, log_dir: Path, *, status_every: float = 60.0,
              poll: float = 0.5, echo=print) -> dict[str, float]:
    """Run every job once its ``after`` jobs have finished, at most ``workers`` at a
    time, in list order among the ready ones. Returns name -> seconds taken. Raises
    ``JobFailed`` after the running jobs finish if any job exits non-zero."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    check_graph(jobs)
    log_dir.mkdir(parents=True, exist_ok=True)
    pending, running, seconds = list(jobs), [], {}
    failed: list[tuple[_Running, int]] = []
    last_status = time.time()
    while pending or running:
        while not failed and pending and len(running) < workers:
            ready = [j for j in pending if set(j.after) <= set(seconds)]
            if not ready:
                break
            running.append(_start(ready[0], log_dir, echo))
            pending.remove(ready[0])
        if not running:
            break
        time.sleep(poll)
        for r in list(running):
            rc = r.process.poll()
            if rc is None:
                continue
            running.remove(r)
            took = time.time() - r.started
            if rc == 0:
                seconds[r.job.name] = round(took, 1)
                echo(f"  done {r.job.name} in {took / 60:.1f} min")
            else:
                failed.append((r, rc))
                echo(f"  FAILED {r.job.name} (exit {rc}); waiting for the running jobs")
        if running and time.time() - last_status >= status_every:
            last_status = time.time()
            echo("  " + " | ".join(_status(r) for r in running))
    if failed:
        r, rc = failed[0]
        raise JobFailed(f"job {r.job.name!r} failed (exit {rc}); log {r.log}:\n"
                        f"{log_tail(r.log)}")
    return seconds


def _status(r: _Running) -> str:
    text = last_progress(r.log) or "starting"
    return text if text.startswith(r.job.name) else f"{r.job.name}: {text}"


def _start(job: Job, log_dir: Path, echo) -> _Running:
    log = log_dir / f"{job.name}.log"
    echo(f"  start {job.name} (log {log})")
    with open(log, "ab") as f:
        process = subprocess.Popen(job.command, stdout=f, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL)
    return _Running(job, process, log)
