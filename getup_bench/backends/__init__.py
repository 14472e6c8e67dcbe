"""Physics backends behind one interface: ``mujoco`` (CPU, default) and ``warp`` (MuJoCo-Warp, GPU)."""

from __future__ import annotations

from collections.abc import Sequence

from getup_bench.backends.base import RANDOMIZABLE_FIELDS, Backend
from getup_bench.robots.robot import Robot

BACKENDS = ("mujoco", "warp")


def make_backend(
    name: str, robots: Sequence[Robot], num_envs: int, device: str | None = None, **kwargs
) -> Backend:
    """Create backend ``name`` for ``num_envs`` slots over ``robots``."""
    if name in ("mujoco", "cpu"):
        if device not in (None, "cpu"):
            raise ValueError(
                f"the mujoco backend runs on the CPU; got device={device!r} (use backend='warp')"
            )
        from getup_bench.backends.mujoco_cpu import MujocoCPUBackend

        return MujocoCPUBackend(robots, num_envs, **kwargs)
    if name == "warp":
        from getup_bench.backends.warp import WarpBackend

        return WarpBackend(robots, num_envs, device=device, **kwargs)
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "RANDOMIZABLE_FIELDS", "Backend", "make_backend"]
