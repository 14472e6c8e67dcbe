"""Device-side checks read back one call late, so the host never waits for work it just queued.

A GPU step that must be checked (buffer overflow bits, non-finite actions) copies its flags to
pinned host memory with ``non_blocking=True`` and records a CUDA event; the host reads a copy
only once a newer one has been queued, by which time the GPU is (almost always) past it. Errors
therefore surface one call late and name both calls.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np


class LaggedCopies:
    """A FIFO of ``(label, host copy, event)``; pinned buffers and events are reused.

    ``cuda=False`` keeps plain numpy copies (the CPU test path of the same logic).
    """

    def __init__(self, cuda: bool):
        self.cuda = cuda
        self._pending: list[tuple[str, object, object]] = []
        self._free: dict[tuple, list[tuple[object, object]]] = {}

    def __len__(self) -> int:
        return len(self._pending)

    def push(self, label: str, flags) -> None:
        """Queue a copy of device tensor ``flags`` (a numpy array or CPU tensor when not CUDA)."""
        if not self.cuda:
            host = flags.numpy().copy() if hasattr(flags, "numpy") else np.array(flags)
            self._pending.append((label, host, None))
            return
        import torch

        key = (tuple(flags.shape), flags.dtype)
        free = self._free.setdefault(key, [])
        if free:
            host, event = free.pop()
        else:
            host = torch.empty(key[0], dtype=flags.dtype, pin_memory=True)
            event = torch.cuda.Event()
        host.copy_(flags, non_blocking=True)
        event.record(torch.cuda.current_stream(flags.device))
        self._pending.append((label, host, event))

    def pop(self, keep: int = 0) -> Iterator[tuple[str, np.ndarray]]:
        """Yield ``(label, flags)`` of all pending copies but the newest ``keep``, oldest first."""
        while len(self._pending) > keep:
            label, host, event = self._pending.pop(0)
            if event is None:
                yield label, host
                continue
            event.synchronize()
            flags = host.numpy().copy()
            self._free[(tuple(host.shape), host.dtype)].append((host, event))
            yield label, flags
