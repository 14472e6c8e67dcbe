"""Execute a sweep: resumable, retrying, on a local process pool or a Ray cluster."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from getup_bench.sweep.collect import is_finished, merge_groups
from getup_bench.sweep.manifest import ERROR_TAIL_CHARS, Manifest, RunRecord, exclusive, format_duration
from getup_bench.sweep.runner import CliRunner, Runner, log_path, terminate_live
from getup_bench.sweep.spec import Run, RunKey, SweepConfig

ENGINES = ("local", "ray")


class SweepError(RuntimeError):
    """A sweep that cannot start (bad resources, no Ray, another sweep in the folder)."""


@dataclass(frozen=True)
class Resources:
    """Per-run resources and the number of runs in flight."""

    workers: int
    cpus_per_run: float = 1.0
    gpus_per_run: float = 0.0


@dataclass
class SweepOutcome:
    """What one invocation did: counts over the sweep's runs, and the files it wrote."""

    counts: dict[str, int]
    ran: int
    skipped: int
    failed: list[RunKey] = field(default_factory=list)
    results: dict[tuple[str, str, str], Path] = field(default_factory=dict)
    report: Path | None = None


def visible_gpus() -> list[str]:
    """GPU ids this process may use: ``CUDA_VISIBLE_DEVICES``, else ``nvidia-smi -L``, else none."""
    env = os.environ.get("CUDA_VISIBLE_DEVICES")
    if env is not None:
        return [g for g in env.split(",") if g.strip() and g.strip() != "-1"]
    smi = shutil.which("nvidia-smi")
    if not smi:
        return []
    try:
        out = subprocess.run([smi, "-L"], capture_output=True, text=True, timeout=10, check=False).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    return [str(i) for i, line in enumerate(out.splitlines()) if line.startswith("GPU ")]


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def local_resources(
    workers: int | None, cpus_per_run: float, gpus_per_run: float
) -> tuple[Resources, list[str]]:
    """Workers that fit this machine, and the ``CUDA_VISIBLE_DEVICES`` of each worker slot."""
    if cpus_per_run <= 0 or gpus_per_run < 0:
        raise SweepError("--cpus-per-run must be > 0 and --gpus-per-run >= 0")
    fit = max(1, int(cpu_count() // cpus_per_run))
    slots: list[str] = []
    if gpus_per_run > 0:
        gpus = visible_gpus()
        if gpus_per_run >= 1:
            if gpus_per_run != int(gpus_per_run):
                raise SweepError(
                    f"--gpus-per-run {gpus_per_run:g}: use a whole number, or a fraction like 0.5"
                )
            g = int(gpus_per_run)
            slots = [",".join(gpus[i : i + g]) for i in range(0, len(gpus) - g + 1, g)]
        else:
            per = round(1 / gpus_per_run)
            slots = [gpu for gpu in gpus for _ in range(per)]
        if not slots:
            raise SweepError(f"--gpus-per-run {gpus_per_run:g} but {len(gpus)} GPU(s) are visible here")
        fit = min(fit, len(slots))
    n = fit if workers is None else workers
    if n < 1:
        raise SweepError(f"--workers must be >= 1, got {n}")
    return Resources(n, cpus_per_run, gpus_per_run), slots


class _LocalPool:
    """At most ``workers`` runs at a time, each in a thread that waits on its subprocess."""

    def __init__(self, runner: Runner, out_dir: Path, res: Resources, gpu_slots: list[str]) -> None:
        self.runner, self.out_dir, self.res = runner, out_dir, res
        self.pool = cf.ThreadPoolExecutor(max_workers=res.workers, thread_name_prefix="sweep")
        self.free = deque(range(res.workers))
        self.gpu_slots = gpu_slots
        self.slot_of: dict[cf.Future, int] = {}

    def submit(self, run: Run) -> cf.Future:
        slot = self.free.popleft()
        env = {"CUDA_VISIBLE_DEVICES": self.gpu_slots[slot % len(self.gpu_slots)]} if self.gpu_slots else {}
        # like Ray does for its tasks: math libraries use the run's CPUs, not every core of the machine
        threads = str(max(1, int(self.res.cpus_per_run)))
        env |= {v: threads for v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS") if v not in os.environ}
        fut = self.pool.submit(self.runner, run, self.out_dir, env)
        self.slot_of[fut] = slot
        return fut

    def release(self, fut: cf.Future) -> None:
        self.free.append(self.slot_of.pop(fut))

    def close(self, cancel: bool) -> None:
        if cancel:
            terminate_live()
        self.pool.shutdown(wait=True, cancel_futures=True)


def _ray_run(runner: Runner, run: Run, out_dir: str) -> str:
    """The body of a Ray task: one run on whatever node Ray picked (GPUs set by Ray)."""
    return str(runner(run, Path(out_dir), {}))


class _RayPool:
    """Each run a Ray task with ``num_cpus``/``num_gpus``; at most ``workers`` submitted at once."""

    def __init__(
        self, runner: Runner, out_dir: Path, cpus_per_run: float, gpus_per_run: float, address: str | None
    ) -> None:
        try:
            import ray
        except ImportError:
            raise SweepError("--engine ray needs Ray: pip install 'getup-bench[ray]'") from None
        if cpus_per_run <= 0 or gpus_per_run < 0:
            raise SweepError("--cpus-per-run must be > 0 and --gpus-per-run >= 0")
        self.ray, self.started = ray, False
        if not ray.is_initialized():
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                ray.init(address=address, **kw)
            else:
                ray.init(num_cpus=cpu_count(), num_gpus=len(visible_gpus()), **kw)
                self.started = True
        self.task = ray.remote(num_cpus=cpus_per_run, num_gpus=gpus_per_run, max_retries=0)(_ray_run)
        self.runner, self.out_dir = runner, out_dir
        self.cpus_per_run, self.gpus_per_run = cpus_per_run, gpus_per_run
        self.refs: dict[cf.Future, Any] = {}

    def resources(self, workers: int | None) -> Resources:
        """``workers``, or as many runs as the cluster's CPUs and GPUs fit."""
        if workers is None:
            total = self.ray.cluster_resources()
            workers = int(total.get("CPU", 0) // self.cpus_per_run)
            if self.gpus_per_run > 0:
                workers = min(workers, int(total.get("GPU", 0) // self.gpus_per_run))
            if workers < 1:
                raise SweepError(
                    f"a run needs {self.cpus_per_run:g} CPU(s) and {self.gpus_per_run:g} GPU(s); the Ray "
                    f"cluster has {total.get('CPU', 0):g} CPU(s) and {total.get('GPU', 0):g} GPU(s)"
                )
        elif workers < 1:
            raise SweepError(f"--workers must be >= 1, got {workers}")
        return Resources(workers, self.cpus_per_run, self.gpus_per_run)

    def submit(self, run: Run) -> cf.Future:
        ref = self.task.remote(self.runner, run, str(self.out_dir))
        fut = ref.future()
        self.refs[fut] = ref
        return fut

    def release(self, fut: cf.Future) -> None:
        self.refs.pop(fut, None)

    def close(self, cancel: bool) -> None:
        if cancel:
            for ref in self.refs.values():
                with contextlib.suppress(Exception):
                    self.ray.cancel(ref, force=True)
        if self.started:
            self.ray.shutdown()


def reconcile(m: Manifest, keys: set[RunKey], retry_failed: bool) -> tuple[list[RunRecord], int]:
    """Bring the manifest in line with the files: runs with a valid eval.json are done, runs left
    ``running`` by a killed sweep (or ``done`` whose file vanished) are pending again.
    Returns (runs to do, runs already done)."""
    todo, done = [], 0
    for rec in m.select(keys):
        if is_finished(rec.key, m.out_dir):
            if rec.state != "done":
                rec.state, rec.error = "done", None
                rec.finished = rec.finished or os.path.getmtime(rec.key.eval_path(m.out_dir))
            done += 1
            continue
        if rec.state == "failed" and not retry_failed:
            continue
        if rec.state != "pending":
            rec.state, rec.failures = "pending", 0 if rec.state in ("failed", "done") else rec.failures
        todo.append(rec)
    return todo, done


ProgressFn = Callable[[Manifest, set[RunKey], int], None]


def run_sweep(
    config: SweepConfig,
    out_dir: str | Path,
    *,
    engine: str = "local",
    workers: int | None = None,
    cpus_per_run: float = 1.0,
    gpus_per_run: float = 0.0,
    retries: int = 2,
    address: str | None = None,
    runner: Runner | None = None,
    retry_failed: bool = True,
    progress: bool | ProgressFn = True,
    report: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepOutcome:
    """Run every run of ``config`` not finished in ``out_dir``; merge results; write the report.

    A run that fails is retried up to ``retries`` more times, then marked failed; the others go on.
    ``runner`` defaults to :class:`CliRunner` (``getup-bench run`` in a subprocess).
    """
    if engine not in ENGINES:
        raise SweepError(f"unknown engine {engine!r}; use one of {', '.join(ENGINES)}")
    if retries < 0:
        raise SweepError(f"--retries must be >= 0, got {retries}")
    out_dir = Path(out_dir).resolve()
    runner = runner or CliRunner()
    say = log or _say
    with exclusive(out_dir):
        m = Manifest.open(out_dir, config)
        keys = {r.key for r in config.runs}
        todo, skipped = reconcile(m, keys, retry_failed)
        order = {r.key: i for i, r in enumerate(config.runs)}
        todo.sort(key=lambda rec: order[rec.key])  # in the order the sweep file lists them
        m.save()
        ran, failed = 0, []
        if todo:
            pool: _LocalPool | _RayPool
            if engine == "local":
                res, slots = local_resources(workers, cpus_per_run, gpus_per_run)
                pool = _LocalPool(runner, out_dir, res, slots)
            else:
                pool = _RayPool(runner, out_dir, cpus_per_run, gpus_per_run, address)
                try:
                    res = pool.resources(workers)
                except SweepError:
                    pool.close(cancel=False)
                    raise
            m.meta |= {"engine": engine, "address": address, "workers": res.workers,
                       "cpus_per_run": cpus_per_run, "gpus_per_run": gpus_per_run, "retries": retries}  # fmt: skip
            ran, failed = _execute(m, keys, todo, pool, res, retries, progress, say)
        results = merge_groups([r.key for r in m.select(keys, "done")], out_dir)
        report_path = None
        if report:
            from getup_bench.sweep.report import write_report

            report_path = write_report(m, keys)
        return SweepOutcome(m.counts(), ran, skipped, failed, results, report_path)


@contextlib.contextmanager
def _stop_on_sigterm() -> Iterator[None]:
    """SIGTERM behaves like Ctrl-C (so live runs are stopped and the manifest saved)."""
    if sys.platform == "win32" or not _is_main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _execute(
    m: Manifest,
    keys: set[RunKey],
    todo: list[RunRecord],
    pool: _LocalPool | _RayPool,
    res: Resources,
    retries: int,
    progress: bool | ProgressFn,
    say: Callable[[str], None],
) -> tuple[int, list[RunKey]]:
    queue = deque(todo)
    inflight: dict[cf.Future, RunRecord] = {}
    ran, failed = 0, []
    show = _Progress(m, keys, res.workers) if progress is True else None
    cancel = True
    try:
        with _stop_on_sigterm():
            changed = True
            while queue or inflight:
                while queue and len(inflight) < res.workers:
                    changed = True
                    rec = queue.popleft()
                    rec.state, rec.attempts, rec.started, rec.finished = (
                        "running",
                        rec.attempts + 1,
                        time.time(),
                        None,
                    )
                    rec.log = str(log_path(rec.key, m.out_dir).relative_to(m.out_dir))
                    inflight[pool.submit(rec.run)] = rec
                if changed:
                    m.save()
                _show(show, progress, m, keys, res.workers)
                done, _ = cf.wait(inflight, timeout=1.0, return_when=cf.FIRST_COMPLETED)
                changed = bool(done)
                for fut in done:
                    rec = inflight.pop(fut)
                    pool.release(fut)
                    rec.finished = time.time()
                    exc = fut.exception()
                    if exc is None:
                        rec.state, rec.error, rec.duration_s = (
                            "done",
                            None,
                            rec.finished - (rec.started or rec.finished),
                        )
                        ran += 1
                        continue
                    rec.failures += 1
                    rec.error = _error_text(exc)
                    if rec.failures <= retries:
                        rec.state = "pending"
                        queue.append(rec)
                        say(f"{rec.key.label}: failed (attempt {rec.failures} of {retries + 1}); retrying")
                    else:
                        rec.state = "failed"
                        failed.append(rec.key)
                        say(f"{rec.key.label}: FAILED after {rec.failures} attempt(s):\n{rec.error}")
            cancel = False
    finally:
        for rec in inflight.values():  # interrupted: these did not finish
            rec.state, rec.started = "pending", None
        pool.close(cancel)
        m.save()
        if show:
            show.close()
    return ran, failed


def _say(msg: str) -> None:
    from tqdm import tqdm

    tqdm.write(msg, file=sys.stderr)


def _error_text(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    cause = getattr(exc, "cause", None)  # ray.exceptions.RayTaskError wraps the task's exception
    if cause is not None and str(cause):
        text = str(cause)
    return text[-ERROR_TAIL_CHARS:]


def _show(
    show: _Progress | None, progress: bool | ProgressFn, m: Manifest, keys: set[RunKey], workers: int
) -> None:
    if show is not None:
        show.update()
    elif callable(progress):
        progress(m, keys, workers)


def status_line(m: Manifest, keys: set[RunKey] | None, workers: int) -> str:
    """``12/280 done, 4 running, 1 failed, 263 pending, ETA 3h10m``."""
    recs = m.select(keys)
    c = {s: sum(r.state == s for r in recs) for s in ("done", "running", "failed", "pending")}
    eta = m.eta_s(workers, keys)
    return (
        f"{c['done']}/{len(recs)} done, {c['running']} running, {c['failed']} failed, {c['pending']} pending, "
        f"ETA {format_duration(eta) if eta is not None else '?'}"
    )


class _Progress:
    """A live tqdm line on a terminal; elsewhere (logs) the status line whenever a count changes."""

    def __init__(self, m: Manifest, keys: set[RunKey], workers: int) -> None:
        from tqdm import tqdm

        self.m, self.keys, self.workers, self.last = m, keys, workers, ""
        self.bar = None
        if sys.stderr.isatty():
            self.bar = tqdm(total=len(keys), desc=f"sweep {m.name}", unit="run", dynamic_ncols=True,
                            bar_format="{desc}: |{bar}| {elapsed}{postfix}")  # fmt: skip

    def update(self) -> None:
        line = status_line(self.m, self.keys, self.workers)
        if self.bar is None:
            counts = line.split(", ETA")[0]
            if counts != self.last:
                print(f"sweep {self.m.name}: {line}", file=sys.stderr, flush=True)
                self.last = counts
            return
        self.bar.n = sum(r.state in ("done", "failed") for r in self.m.select(self.keys))
        self.bar.set_postfix_str(line, refresh=True)

    def close(self) -> None:
        self.update()
        if self.bar is not None:
            self.bar.close()
