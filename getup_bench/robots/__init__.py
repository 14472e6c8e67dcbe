"""Robots: the canonical contract, the built-in parametric library and the morphology sampler."""

from __future__ import annotations

import difflib
import functools

from getup_bench.robots.builder import build_robot
from getup_bench.robots.loader import load
from getup_bench.robots.params import BUILTIN_PARAMS, BUILTIN_REVISIONS, RobotParams
from getup_bench.robots.robot import Robot
from getup_bench.robots.sampler import sample_morphology

# Paper order.
BUILTIN_ROBOTS: tuple[str, ...] = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")


def revisions(name: str) -> tuple[int, ...]:
    """The revisions of built-in robot ``name`` (1 is the original model)."""
    return (1, *sorted(r for n, r in BUILTIN_REVISIONS if n == name))


def builtin(name: str, revision: int | None = None) -> Robot:
    """The built-in parametric model of robot ``name`` (one of :data:`BUILTIN_ROBOTS`), cached.

    ``revision`` (None: 1, the original model) picks a revised model of :data:`BUILTIN_REVISIONS`;
    a revision keeps the robot's name and has its own model hash (and so its own banks).
    """
    return _builtin(name, 1 if revision is None else int(revision))


@functools.lru_cache(maxsize=16)
def _builtin(name: str, revision: int) -> Robot:
    if name not in BUILTIN_PARAMS:
        close = difflib.get_close_matches(name, BUILTIN_ROBOTS, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ValueError(f"unknown built-in robot {name!r}{hint}; valid: {', '.join(BUILTIN_ROBOTS)}")
    if revision == 1:
        return build_robot(BUILTIN_PARAMS[name], source="builtin")
    if (name, revision) not in BUILTIN_REVISIONS:
        known = ", ".join(map(str, revisions(name)))
        raise ValueError(f"built-in robot {name!r} has no revision {revision}; revisions: {known}")
    robot = build_robot(BUILTIN_REVISIONS[name, revision], source="builtin")
    robot.metadata["revision"] = revision
    return robot


__all__ = [
    "BUILTIN_REVISIONS",
    "BUILTIN_ROBOTS",
    "Robot",
    "RobotParams",
    "build_robot",
    "builtin",
    "load",
    "revisions",
    "sample_morphology",
]
