"""Robot keys, display tokens and the task ids the leaderboards and plots refer to."""

from __future__ import annotations

try:
    from getup_bench.tasks.registry import ROBOT_TOKENS, ROBOTS
except ImportError:  # the registry is optional for reading leaderboards
    ROBOTS = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
    ROBOT_TOKENS = {
        "bez1": "Bez1", "op3_rot": "OP3Rot", "bez2": "Bez2", "bez3": "Bez3",
        "sigmaban": "Sigmaban", "wolfgang": "Wolfgang", "nugus": "Nugus",
    }  # fmt: skip

SCALING_TARGETS = ("wolfgang", "sigmaban")
SCALING_KEYS = ("k1", "k2", "k3", "k4", "k5", "k6")
SHARED_TASK = "GetUp-LOO-Wolfgang-v0"  # the paper's "best shared policy" (trained without Wolfgang)


def token(robot: str) -> str:
    return ROBOT_TOKENS.get(robot, robot)


def robot_from_token(tok: str) -> str | None:
    return {v: k for k, v in ROBOT_TOKENS.items()}.get(tok)


def specialist_task(robot: str) -> str:
    return f"GetUp-{token(robot)}-v0"


def loo_task(robot: str) -> str:
    return f"GetUp-LOO-{token(robot)}-v0"


def scale_task(target: str, key: str) -> str:
    return f"GetUp-Scale-{token(target)}-{key}-v0"
