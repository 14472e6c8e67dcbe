"""Write the built-in robots' training and evaluation banks into the package and pin their hashes.

Every built-in robot gets ``getup_bench/tasks/banks_data/<robot>-<split>.npz`` for the task specs'
default bank settings (``BankSpec``), each revised model (``BUILTIN_REVISIONS``)
``<robot>-rev<n>-<split>.npz``, and ``pinned.json`` records each file's key, content hash
and the generator fingerprint they were made with. Run it after changing a built-in model or the
bank generator (the test suite fails until the shipped banks match both):

    .venv/bin/python tools/ship_banks.py            # build what the cache lacks, then ship
    .venv/bin/python tools/ship_banks.py --check    # rebuild from scratch and compare with the pins
    .venv/bin/python tools/ship_banks.py --check --only bez2@2    # only some models
"""

from __future__ import annotations

import argparse
import json
import sys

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


def cached_or_built(robot, split: str) -> B.Bank:
    """The bank from the user cache (verified) or freshly generated, never the shipped copy."""
    seed, size, generator = settings(split)
    path = B.bank_path(robot, split, seed, size, generator)
    if path.exists():  # files of older versions record no hash: `--check` regenerates those too
        bank = B.Bank.from_file(path)
        return bank if bank.recorded_hash is None else bank.check(path, None, B.rebuild_hint(robot, split))
    bank = B.generate_bank(robot, size, seed, split, generator, progress=True)
    atomic_write_bytes(path, bank.to_bytes())
    return bank


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="regenerate every bank and compare with the pins")
    ap.add_argument(
        "--only", nargs="+", metavar="ROBOT", help="with --check: only these models (name, or name@revision)"
    )
    args = ap.parse_args(argv)
    if args.only and not args.check:
        ap.error("--only applies to --check (shipping writes the whole table)")
    pins = {"generator_fingerprint": B.generator_fingerprint(), "banks": {}}
    mismatched = []
    B.SHIPPED_DIR.mkdir(exist_ok=True)
    models = [(name, rev) for name in BUILTIN_ROBOTS for rev in revisions(name)]
    if args.only:
        names = {f"{n}@{r}": (n, r) for n, r in models} | {n: (n, 1) for n, _ in models}
        unknown = [m for m in args.only if m not in names]
        if unknown:
            ap.error(f"--only: unknown models {', '.join(unknown)}; valid: {', '.join(names)}")
        models = [m for m in models if m in {names[o] for o in args.only}]
    for name, rev in models:
        robot = builtin(name, rev)
        stem = name if rev == 1 else f"{name}-rev{rev}"
        for split in ("train", "eval"):
            seed, size, generator = settings(split)
            key = B.bank_key(robot, split, seed, size, generator)
            if args.check:
                bank = B.generate_bank(robot, size, seed, split, generator, progress=True)
                pinned = B.pinned_hash(robot, split, seed, size, generator)
                status = "ok" if bank.hash == pinned else f"MISMATCH (pinned {pinned})"
                if bank.hash != pinned:
                    mismatched.append(key)
                print(f"{key}: {bank.hash} {status}")
                continue
            bank = cached_or_built(robot, split)
            file = f"{stem}-{split}.npz"
            atomic_write_bytes(B.SHIPPED_DIR / file, bank.to_bytes())
            pins["banks"][key] = {"file": file, "hash": bank.hash, "states": len(bank), "model_hash": robot.model_hash}
            print(f"{file}: {bank.hash} ({len(bank)} states)")
    if args.check:
        return 1 if mismatched else 0
    atomic_write_bytes(B.PINNED_FILE, (json.dumps(pins, indent=1, sort_keys=True) + "\n").encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
