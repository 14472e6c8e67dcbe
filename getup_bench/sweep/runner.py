"""Run one sweep run as an isolated, killable ``getup-bench run`` subprocess."""

from __future__ import annotations

import contextlib
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from getup_bench.sweep.manifest import ATTEMPT_HEADER, ERROR_TAIL_CHARS
from getup_bench.sweep.spec import Run, RunKey

# runner(run, out_dir, env) -> path of the run's eval.json; raises on failure.
Runner = Callable[[Run, Path, Mapping[str, str]], Path]

# Linux: the run gets SIGKILL if the thread that started it dies (the sweep was killed -9), so a
# killed sweep leaves no orphan runs writing into the folder behind a restarted one.
_LAUNCH = (
    "import ctypes,os,signal,sys;ctypes.CDLL(None).prctl(1,signal.SIGKILL);"
    "os.getppid()==int(sys.argv[1]) or os._exit(70);os.execvp(sys.argv[2],sys.argv[2:])"
)
_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()


class RunFailed(RuntimeError):
    """A run that exited non-zero, timed out, or left no readable eval.json."""

    def __init__(self, message: str, tail: str = "") -> None:
        super().__init__(message + (f"\n{tail}" if tail else ""))
        self.tail = tail


def default_command() -> tuple[str, ...]:
    """``$GETUP_BENCH_SWEEP_COMMAND`` (split like a shell line), else this Python's ``-m getup_bench``."""
    env = os.environ.get("GETUP_BENCH_SWEEP_COMMAND")
    return tuple(shlex.split(env)) if env else (sys.executable, "-m", "getup_bench")


def log_path(key: RunKey, out_dir: str | Path) -> Path:
    return Path(out_dir) / "logs" / key.task / f"{key.agent}-{key.preset}" / f"seed-{key.seed}.log"


def _tail(path: Path, start: int, chars: int = ERROR_TAIL_CHARS) -> str:
    with path.open("rb") as f:
        f.seek(start)
        text = f.read().decode("utf-8", "replace")
    return text[-chars:].strip()


def terminate_live(grace_s: float = 5.0) -> None:
    """Stop every run subprocess this process started (SIGTERM, then SIGKILL after ``grace_s``)."""
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for p in procs:
        _signal_group(p, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal_group(p, signal.SIGKILL)


def _signal_group(p: subprocess.Popen, sig: int) -> None:
    """Signal the run's own process group (it and whatever it started)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(p.pid, sig)


def run_one(
    run: Run,
    out_dir: str | Path,
    env: Mapping[str, str] | None = None,
    *,
    command: Sequence[str] | None = None,
    timeout_s: float | None = None,
) -> Path:
    """Run ``getup-bench run ... --seeds K --out out_dir`` for one run; return its eval.json.

    Output goes to ``out_dir/logs/<task>/<agent>-<preset>/seed-K.log`` (appended per attempt).
    The run gets its own process group, so a timeout kills everything it started; the sweep's
    signal handlers stop live runs when the sweep itself is stopped.
    """
    from getup_bench.sweep.collect import read_eval

    out_dir = Path(out_dir)
    argv = [*(command or default_command()), *run.cli_args(out_dir)]
    launch = [sys.executable, "-c", _LAUNCH, str(os.getpid())] if sys.platform.startswith("linux") else []
    log = log_path(run.key, out_dir)
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("ab") as f:
        f.write(f"{ATTEMPT_HEADER}{time.strftime('%Y-%m-%d %H:%M:%S')} {shlex.join(argv)}\n".encode())
        f.flush()
        start = f.tell()
        proc = subprocess.Popen(
            launch + argv,
            stdin=subprocess.DEVNULL,
            stdout=f,
            stderr=subprocess.STDOUT,
            env={**os.environ, **(env or {})},
            start_new_session=True,
        )
        with _LIVE_LOCK:
            _LIVE.add(proc)
        try:
            rc = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
            raise RunFailed(f"{run.key.label}: timed out after {timeout_s:g} s", _tail(log, start)) from None
        except BaseException:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
            raise
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(proc)
    if rc != 0:
        how = f"killed by signal {-rc}" if rc < 0 else f"exit code {rc}"
        raise RunFailed(f"{run.key.label}: getup-bench run failed ({how}); log: {log}", _tail(log, start))
    path = run.key.eval_path(out_dir)
    try:
        read_eval(run.key, out_dir)
    except (OSError, ValueError) as exc:
        raise RunFailed(
            f"{run.key.label}: exited 0 but {path} is missing or unreadable: {exc}", _tail(log, start)
        ) from None
    return path


@dataclass(frozen=True)
class CliRunner:
    """:func:`run_one` with a fixed command, timeout and extra environment (picklable, for Ray)."""

    command: tuple[str, ...] | None = None
    timeout_s: float | None = None
    env: tuple[tuple[str, str], ...] = ()

    def __call__(self, run: Run, out_dir: Path, env: Mapping[str, str] | None = None) -> Path:
        return run_one(
            run, out_dir, {**dict(self.env), **(env or {})}, command=self.command, timeout_s=self.timeout_s
        )
