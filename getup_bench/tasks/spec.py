"""Frozen, hashed task specifications: what a result names when it says what it ran."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field


@dataclass(frozen=True)
class DomainRandomization:
    """Per-episode randomization ranges (the paper's table; upstream never applied them).

    Each value is the half-width of a uniform multiplicative factor 1 +/- value, except
    ``imu_offset_deg`` (per-axis rotation of the observed trunk orientation and gyro, degrees) and
    ``com`` (trunk CoM shift as a fraction of the robot's torso length, per axis).
    """

    mass: float = 0.10
    com: float = 0.10
    ground_friction: float = 0.15
    actuator_friction: float = 0.15
    servo_gain: float = 0.10
    imu_offset_deg: float = 3.0


NO_RANDOMIZATION = DomainRandomization(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class BankSpec:
    """Fallen-state banks: training and evaluation come from disjoint seed ranges.

    Evaluation banks hold only states that need a get-up; training banks follow upstream's
    distribution, near-standing starts included (see ``getup_bench.tasks.banks``).
    """

    train_generator: str = "fall-train-v1"
    eval_generator: str = "fall-v1"
    train_size: int = 1024
    train_seed: int = 0
    eval_size: int = 100
    eval_seed: int = 1_000_000


@dataclass(frozen=True)
class ProceduralSpec:
    """Training on sampled morphologies (``getup_bench.robots.sample_morphology``)."""

    num_morphologies: int = 64
    seed: int = 0


@dataclass(frozen=True)
class TaskSpec:
    """One standardized task. ``hash`` covers everything that changes what a result means."""

    id: str
    family: str  # "specialist" | "loo" | "all" | "scale" | "procedural"
    train_robots: tuple[str, ...]
    eval_robots: tuple[str, ...]
    zero_shot_robots: tuple[str, ...] = ()
    semantics: str = "v0"
    train_randomization: DomainRandomization = DomainRandomization()
    eval_randomization: DomainRandomization = NO_RANDOMIZATION
    banks: BankSpec = BankSpec()
    procedural: ProceduralSpec | None = None
    assets: str = "builtin"  # "builtin" or an installed official asset set such as "uhg"
    # (robot, revision) of the built-in models that are not revision 1 (getup_bench.robots.builtin);
    # they apply to the built-in asset set only.
    builtin_revisions: tuple[tuple[str, int], ...] = ()
    description: str = field(default="", compare=False)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def revision(self, robot: str) -> int | None:
        """The built-in model revision this task runs ``robot`` at (None: revision 1 or not built-in)."""
        return dict(self.builtin_revisions).get(robot) if self.assets == "builtin" else None

    @property
    def hash(self) -> str:
        """sha256 (16 hex) of the spec without its free-text description. Built-in revisions enter
        only where they apply (built-in assets, at least one), so every other spec keeps the hash it
        had before revisions existed."""
        payload = self.to_dict()
        payload.pop("description")
        if not self.builtin_revisions or self.assets != "builtin":
            payload.pop("builtin_revisions")
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_assets(self, assets: str) -> TaskSpec:
        """The same task on another asset set (its own hash and banks)."""
        return dataclasses.replace(self, assets=assets)
