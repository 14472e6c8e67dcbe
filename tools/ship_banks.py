"""Write the built-in robots' training and evaluation banks into the package and pin their hashes.

Every built-in robot gets ``getup_bench/tasks/banks_data/<robot>-<split>.npz`` for the task specs'
default bank settings (``BankSpec``), each revised model (``BUILTIN_REVISIONS``)
``<robot>-rev<n>-<split>.npz``, and its posed training starts (``banks.POSED``: crouch, sitting,
squat; ``POSED_BANK_SIZE`` states, seed 0) ``<robot>-<kind>.npz``. ``pinned.json`` records each
file's key and content hash and the generator fingerprints they were made with. Run it after
changing a built-in model or a bank generator (the test suite fails until the shipped banks match):

    .venv/bin/python tools/ship_banks.py            # build what the cache lacks, then ship
    .venv/bin/python tools/ship_banks.py --jobs 8   # the same, building 8 banks at a time
    .venv/bin/python tools/ship_banks.py --check    # rebuild from scratch and compare with the pins
    .venv/bin/python tools/ship_banks.py --check --only bez2@2    # only some models
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import sys
from pathlib import Path

from getup_bench._io import atomic_write_bytes
from getup_bench.robots import BUILTIN_ROBOTS, builtin, revisions
from getup_bench.tasks import banks as B
from getup_bench.tasks.spec import BankSpec


def settings(split: str) -> tuple[int, int, str]:
    """(seed, size, generator) of the default banks of ``split``."""
    b = BankSpec()
    if split == "train":
        return b.train_seed, b.train_size, b.train_generator
    return b.eval_seed, b.eval_size, b.eval_generator


def _shipped_entry(robot, split: str, seed: int, size: int, generator: str) -> dict | None:
    """The pinned table's entry for this bank while its generator is unchanged, else None."""
    pins = B.pinned_banks()
    pinned = pins.get("posed_fingerprints", {}).get(generator) if generator in B.POSED else pins["generator_fingerprint"]
    entry = pins["banks"].get(B.bank_key(robot, split, seed, size, generator))
    return entry if entry is not None and pinned == B.bank_fingerprint(generator) else None


def shipped_cached_or_built(robot, split: str, seed: int, size: int, generator: str) -> B.Bank:
    """The shipped copy while its generator is unchanged (checked against its pin), else the
    user cache's (verified), else freshly generated."""
    entry = _shipped_entry(robot, split, seed, size, generator)
    if entry is not None:
        path = B.SHIPPED_DIR / entry["file"]
        return B.Bank.from_file(path).check(path, str(entry["hash"]), "rerun tools/ship_banks.py --check")
    path = B.bank_path(robot, split, seed, size, generator)
    if path.exists():  # files of older versions record no hash: `--check` regenerates those too
        bank = B.Bank.from_file(path)
        hint = B.rebuild_hint(robot, split, generator)
        return bank if bank.recorded_hash is None else bank.check(path, None, hint)
    bank = B.build_bank(robot, split, seed, size, generator)
    atomic_write_bytes(path, bank.to_bytes())
    return bank


def shipped_banks(name: str, rev: int) -> list[tuple[str, str, int, int, str]]:
    """(file, split, seed, size, generator) of every bank shipped for one model."""
    stem = name if rev == 1 else f"{name}-rev{rev}"
    banks = [(f"{stem}-{split}.npz", split, *settings(split)) for split in ("train", "eval")]
    banks += [(f"{stem}-{kind.source}.npz", "train", 0, B.POSED_BANK_SIZE, gen) for gen, kind in B.POSED.items()]
    return banks


def _holds(path: Path, bank: B.Bank) -> bool:
    return path.is_file() and B.Bank.from_file(path).hash == bank.hash


def _build_one(job: tuple[str, int, str, int, int, str]) -> str:
    name, rev, split, seed, size, generator = job
    os.environ["GETUP_BENCH_THREADS"] = "1"  # one core per worker
    bank = shipped_cached_or_built(builtin(name, rev), split, seed, size, generator)
    return f"{name}@{rev} {generator} {split}: {bank.hash} ({len(bank)} states)"


def build_missing(models: list[tuple[str, int]], jobs: int) -> None:
    """Build the banks neither shipped (unchanged) nor cached, ``jobs`` at a time, into the cache."""
    todo = []
    for name, rev in models:
        robot = builtin(name, rev)
        for _, split, seed, size, generator in shipped_banks(name, rev):
            shipped = _shipped_entry(robot, split, seed, size, generator) is not None
            if not shipped and not B.bank_path(robot, split, seed, size, generator).exists():
                todo.append((name, rev, split, seed, size, generator))
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        for line in pool.map(_build_one, todo):
            print(f"built {line}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="regenerate every bank and compare with the pins")
    ap.add_argument(
        "--only", nargs="+", metavar="ROBOT", help="with --check: only these models (name, or name@revision)"
    )
    ap.add_argument("--jobs", type=int, default=1, help="build missing banks in this many processes first")
    args = ap.parse_args(argv)
    if args.only and not args.check:
        ap.error("--only applies to --check (shipping writes the whole table)")
    pins = {
        "generator_fingerprint": B.generator_fingerprint(),
        "posed_fingerprints": {gen: B.posed_fingerprint(gen) for gen in B.POSED},
        "banks": {},
    }
    mismatched = []
    B.SHIPPED_DIR.mkdir(exist_ok=True)
    models = [(name, rev) for name in BUILTIN_ROBOTS for rev in revisions(name)]
    if args.only:
        names = {f"{n}@{r}": (n, r) for n, r in models} | {n: (n, 1) for n, _ in models}
        unknown = [m for m in args.only if m not in names]
        if unknown:
            ap.error(f"--only: unknown models {', '.join(unknown)}; valid: {', '.join(names)}")
        models = [m for m in models if m in {names[o] for o in args.only}]
    if args.jobs > 1 and not args.check:
        build_missing(models, args.jobs)
    for name, rev in models:
        robot = builtin(name, rev)
        for file, split, seed, size, generator in shipped_banks(name, rev):
            key = B.bank_key(robot, split, seed, size, generator)
            if args.check:
                bank = B.build_bank(robot, split, seed, size, generator)
                pinned = B.pinned_hash(robot, split, seed, size, generator)
                status = "ok" if bank.hash == pinned else f"MISMATCH (pinned {pinned})"
                if bank.hash != pinned:
                    mismatched.append(key)
                print(f"{key}: {bank.hash} {status}")
                continue
            bank = shipped_cached_or_built(robot, split, seed, size, generator)
            if not _holds(B.SHIPPED_DIR / file, bank):  # npz bytes carry a time stamp: write only changes
                atomic_write_bytes(B.SHIPPED_DIR / file, bank.to_bytes())
            pins["banks"][key] = {"file": file, "hash": bank.hash, "states": len(bank), "model_hash": robot.model_hash}
            print(f"{file}: {bank.hash} ({len(bank)} states)")
    if args.check:
        return 1 if mismatched else 0
    atomic_write_bytes(B.PINNED_FILE, (json.dumps(pins, indent=1, sort_keys=True) + "\n").encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
