"""Robots: the canonical contract, the built-in parametric library and the morphology sampler."""

from __future__ import annotations

import difflib
import functools

from getup_bench.robots.builder import build_robot
from getup_bench.robots.loader import load
from getup_bench.robots.params import BUILTIN_PARAMS, RobotParams
from getup_bench.robots.robot import Robot
from getup_bench.robots.sampler import sample_morphology

# Paper order.
BUILTIN_ROBOTS: tuple[str, ...] = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")


@functools.lru_cache(maxsize=16)
def builtin(name: str) -> Robot:
    """The built-in parametric model of robot ``name`` (one of :data:`BUILTIN_ROBOTS`), cached."""
    if name not in BUILTIN_PARAMS:
        close = difflib.get_close_matches(name, BUILTIN_ROBOTS, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ValueError(f"unknown built-in robot {name!r}{hint}; valid: {', '.join(BUILTIN_ROBOTS)}")
    return build_robot(BUILTIN_PARAMS[name], source="builtin")


__all__ = ["BUILTIN_ROBOTS", "Robot", "RobotParams", "build_robot", "builtin", "load", "sample_morphology"]
