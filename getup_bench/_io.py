"""Small I/O helpers: atomic writes so nothing saved is ever left half-written."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # not POSIX: no locks
    fcntl = None


def figure_png(fig) -> bytes:
    """A matplotlib figure as PNG bytes: 110 dpi, tight, no software stamp (the same bytes each run)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    return buf.getvalue()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temp file in the same folder and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; saved files get the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be read by setting it, which would briefly give files
# that other threads create at that moment mode 0666.
_UMASK = _umask()


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def cache_dir(*parts: str) -> Path:
    """The user cache (``$GETUP_BENCH_CACHE`` or ``~/.cache/getup-bench``), created on demand."""
    root = os.environ.get("GETUP_BENCH_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "getup-bench"
    )
    path = Path(root, *parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


@contextlib.contextmanager
def _flocked(path: Path, flags: int, wait: bool) -> Iterator[bool]:
    """Yields whether the lock is held: False only with ``wait=False`` and another holder."""
    fd = os.open(path, flags, 0o644)
    try:
        try:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
        else:
            yield True
    finally:
        os.close(fd)  # closing it releases the lock


@contextlib.contextmanager
def locked(directory: str | os.PathLike) -> Iterator[Path]:
    """Hold an exclusive ``flock`` on a folder (created if missing), waiting for other holders:
    processes that read a shared folder and rewrite a file in it take turns."""
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    with _flocked(path, os.O_RDONLY, wait=True):
        yield path


@contextlib.contextmanager
def holding(lock_file: str | os.PathLike, *, wait: bool = True) -> Iterator[bool]:
    """Hold an exclusive ``flock`` on ``lock_file`` (created if missing, with its folder); yields
    whether it is held. With ``wait=False`` it does not wait: False if another process holds it."""
    path = Path(lock_file)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _flocked(path, os.O_CREAT | os.O_RDWR, wait) as held:
        yield held
