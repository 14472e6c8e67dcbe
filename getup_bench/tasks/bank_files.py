"""Imported start-state banks: explicit ``(qpos, ctrl)`` sets saved as cached banks, and loading them.

``import_bank`` turns an ``.npz`` (arrays ``qpos`` (M, nq) and ``ctrl`` (M, nu)) or a JSON list of
``{"qpos": [...], "ctrl": [...]}`` into a :class:`~getup_bench.tasks.banks.Bank` in the cache (never
unpickling). ``GetUpEnv(..., bank_file=PATH)`` then starts every episode of that robot from it.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from getup_bench._io import atomic_write_bytes, cache_dir
from getup_bench.robots.robot import Robot
from getup_bench.tasks.banks import Bank, BankError

IMPORTED = "imported"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def read_states(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, ctrl)`` float64 arrays (M, nq), (M, nu) from an ``.npz`` or ``.json`` file."""
    path = Path(path)
    if not path.is_file():
        raise BankError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in ("qpos", "ctrl") if k not in z.files]
                if missing:
                    raise BankError(f"{path}: missing array(s) {missing}; found {sorted(z.files)}")
                qpos, ctrl = z["qpos"], z["ctrl"]
        except BankError:
            raise
        except (OSError, ValueError) as exc:  # not a zip, or object arrays (pickles are refused)
            raise BankError(f"{path}: not a readable .npz of numeric arrays ({exc})") from exc
    elif suffix == ".json":
        try:
            items = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BankError(f"{path}: not valid JSON ({exc})") from exc
        if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
            raise BankError(f'{path}: expected a JSON list of {{"qpos": [...], "ctrl": [...]}} objects')
        try:
            qpos = np.array([x["qpos"] for x in items], dtype=np.float64)
            ctrl = np.array([x["ctrl"] for x in items], dtype=np.float64)
        except KeyError as exc:
            raise BankError(f"{path}: every state needs 'qpos' and 'ctrl' (missing {exc})") from exc
        except (TypeError, ValueError) as exc:
            raise BankError(f"{path}: states must be equal-length lists of numbers ({exc})") from exc
    else:
        raise BankError(f"{path}: unsupported file type {suffix!r}; use .npz or .json")
    return _numeric(qpos, "qpos", path), _numeric(ctrl, "ctrl", path)


def _numeric(a: np.ndarray, key: str, path: Path) -> np.ndarray:
    if a.dtype.kind not in "fiu":
        raise BankError(f"{path}: {key} must be numeric, got dtype {a.dtype}")
    return np.asarray(a, dtype=np.float64)


def validate_states(robot: Robot, qpos: np.ndarray, ctrl: np.ndarray) -> None:
    """Raise :class:`BankError` unless ``qpos``/``ctrl`` are finite (M, nq)/(M, nu) arrays for ``robot``."""
    nq, nu = robot.nq, robot.nu
    if qpos.ndim != 2 or qpos.shape[1] != nq:
        raise BankError(f"qpos must have shape (M, {nq}) for {robot.name} (nq={nq}), got {qpos.shape}")
    if ctrl.ndim != 2 or ctrl.shape[1] != nu:
        raise BankError(f"ctrl must have shape (M, {nu}) for {robot.name} (nu={nu}), got {ctrl.shape}")
    if qpos.shape[0] != ctrl.shape[0]:
        raise BankError(f"qpos has {qpos.shape[0]} states but ctrl has {ctrl.shape[0]}")
    if qpos.shape[0] == 0:
        raise BankError("no states given")
    for key, a in (("qpos", qpos), ("ctrl", ctrl)):
        bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        if bad.size:
            raise BankError(f"{key} has NaN or infinite values in state(s) {bad[:10].tolist()}")
    norm = np.linalg.norm(qpos[:, 3:7], axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
    if bad.size:
        raise BankError(f"qpos[3:7] (root quaternion) is not unit length in state(s) {bad[:10].tolist()}")


def imported_bank_path(robot: Robot, name: str) -> Path:
    return cache_dir("banks", IMPORTED) / f"{robot.name}-{robot.model_hash}-{name}.npz"


def import_bank(path: str | os.PathLike, robot: Robot, name: str | None = None) -> tuple[Bank, Path]:
    """Validate the states in ``path`` for ``robot`` and write them as a bank; returns (bank, cache path)."""
    name = name or Path(path).stem
    if not _NAME.match(name):
        raise BankError(f"bank name {name!r}: use letters, digits, '_', '.', '-' (at most 64)")
    qpos, ctrl = read_states(path)
    validate_states(robot, qpos, ctrl)
    bank = Bank(robot.name, robot.model_hash, IMPORTED, 0, IMPORTED, qpos, ctrl)
    out = imported_bank_path(robot, name)
    atomic_write_bytes(out, bank.to_bytes())
    return bank, out


def load_bank_file(path: str | os.PathLike, robots: Sequence[Robot]) -> tuple[list[Robot], list[Bank]]:
    """The robot of the bank file ``path`` (one of ``robots``, same model) and the bank."""
    bank = Bank.from_file(path)
    if bank.recorded_hash is not None:
        bank.check(path, None, "import the states again (`getup-bench banks import`)")
    names = [r.name for r in robots]
    if bank.robot not in names:
        raise BankError(f"{path}: bank is for robot {bank.robot!r}, which is not one of {names}")
    robot = robots[names.index(bank.robot)]
    if bank.model_hash != robot.model_hash:
        raise BankError(
            f"{path}: bank was made for another model of {robot.name} (model hash {bank.model_hash}, "
            f"this one {robot.model_hash}); import the states again for this model"
        )
    validate_states(robot, np.asarray(bank.qpos, np.float64), np.asarray(bank.ctrl, np.float64))
    return [robot], [bank]
