"""Fetch and verify the official UHG robot models into the user cache.

The upstream model folder (:data:`UHG_SUBDIR` of github.com/:data:`UHG_REPO` at :data:`UHG_COMMIT`) is
installed into ``cache_dir("assets", "uhg")``. Every file is checked against the sha256 and size in the
committed manifest (``uhg_manifest.json``); installation goes through a staging folder and a rename, so
the cache holds either the previous complete set or the new verified one, never a mix.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import shutil
import tarfile
import tempfile
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path, PurePosixPath

from getup_bench._io import atomic_write_json, cache_dir

UHG_ROBOTS: tuple[str, ...] = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
UHG_REPO = "utra-robosoccer/unified-humanoid-getup"
UHG_COMMIT = "2d64e11"  # tag v1.0.0; only the short hash is known here, which codeload resolves
UHG_SUBDIR = "unified_humanoid_get_up_env/mujoco_simulator/model"
UHG_TARBALL_URL = f"https://codeload.github.com/{UHG_REPO}/tar.gz/{UHG_COMMIT}"
LFS_MEDIA_URL = f"https://media.githubusercontent.com/media/{UHG_REPO}/{UHG_COMMIT}/{{path}}"
MANIFEST_PATH = Path(__file__).with_name("uhg_manifest.json")
INSTALL_RECORD = "install.json"
_LFS_MAGIC = b"version https://git-lfs.github.com/spec/v1"


class AssetError(RuntimeError):
    """Fetching or verifying an asset set failed; nothing in the cache was changed."""


@dataclass
class FetchReport:
    """What ``fetch_uhg`` did."""

    target: Path
    source: str
    installed: int = 0  # files written
    already_installed: bool = False
    warnings: list[str] = field(default_factory=list)
    ignored: int = 0  # files in the source that are not in the manifest (not installed)


@cache
def load_manifest() -> dict:
    """The committed manifest: ``files`` maps relative path -> {sha256, size, ...}."""
    return json.loads(MANIFEST_PATH.read_text())


def manifest_digest() -> str:
    return hashlib.sha256(MANIFEST_PATH.read_bytes()).hexdigest()


def uhg_dir() -> Path:
    """Where the official models are installed (may not exist yet)."""
    return cache_dir("assets") / "uhg"


def read_install_record(folder: Path | None = None) -> dict | None:
    path = (folder or uhg_dir()) / INSTALL_RECORD
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def installed_robots(folder: Path | None = None) -> list[str]:
    """Official robots whose scene file is present in ``folder`` (default: the installed set)."""
    folder = folder or uhg_dir()
    return [r for r in UHG_ROBOTS if (folder / f"scene_{r}.xml").is_file()]


def _sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def is_lfs_pointer(data: bytes) -> bool:
    return len(data) < 1024 and data.startswith(_LFS_MAGIC)


def build_manifest(
    src: Path, *, extra: dict | None = None, skip: tuple[str, ...] = ("PROVENANCE.md",)
) -> dict:
    """Manifest of every file under ``src`` (a mirror of the upstream folder); ``extra`` adds entries."""
    files: dict[str, dict] = {}
    for p in sorted(src.rglob("*")):
        rel = p.relative_to(src).as_posix()
        if not p.is_file() or rel in skip:
            continue
        data = p.read_bytes()
        entry: dict = {"sha256": _sha256_bytes(data), "size": len(data)}
        if rel == "LICENSE":
            entry["upstream_path"] = "LICENSE"  # at the repository root upstream
        files[rel] = entry
    files.update(extra or {})
    return {
        "name": "uhg",
        "repo": UHG_REPO,
        "commit": UHG_COMMIT,
        "tag": "v1.0.0",
        "subdir": UHG_SUBDIR,
        "files": dict(sorted(files.items())),
    }


def _resolve_source(path: Path) -> tuple[Path, Path | None]:
    """(model folder, repository root or None) of a local copy: the folder itself or a repo checkout."""
    path = path.expanduser().resolve()
    if (path / UHG_SUBDIR).is_dir():
        return path / UHG_SUBDIR, path
    if not path.is_dir():
        raise AssetError(f"--from {path}: not a folder")
    return path, None


def _collect(
    model_dir: Path, repo_root: Path | None, manifest: dict
) -> tuple[dict[str, bytes], list[str], list[str]]:
    """Read and verify every manifest file. Returns (accepted rel -> bytes, errors, warnings)."""
    accepted: dict[str, bytes] = {}
    errors: list[str] = []
    warnings: list[str] = []
    for rel, entry in manifest["files"].items():
        candidates = [model_dir / rel]
        if entry.get("upstream_path") and repo_root is not None:
            candidates.insert(0, repo_root / entry["upstream_path"])
        path = next((c for c in candidates if c.is_file()), None)
        optional = bool(entry.get("optional"))
        data = path.read_bytes() if path is not None else None
        if data is None:
            problem = f"{rel}: missing"
        elif entry["sha256"] is None:
            accepted[rel] = data
            warnings.append(f"{rel}: accepted unverified (no checksum known), sha256 {_sha256_bytes(data)}")
            continue
        elif len(data) == entry["size"] and _sha256_bytes(data) == entry["sha256"]:
            accepted[rel] = data
            continue
        elif is_lfs_pointer(data):
            problem = f"{rel}: is a Git LFS pointer, not the file (run `git lfs pull` in the copy)"
        else:
            problem = (
                f"{rel}: checksum mismatch (expected sha256 {entry['sha256'][:16]}…, {entry['size']} bytes; "
                f"got {_sha256_bytes(data)[:16]}…, {len(data)} bytes)"
            )
        if optional:
            warnings.append(f"{problem}; not installed ({entry.get('note', 'optional file')})")
        else:
            errors.append(problem)
    return accepted, errors, warnings


def _count_extras(model_dir: Path, manifest: dict) -> int:
    known = set(manifest["files"])
    return sum(
        1 for p in model_dir.rglob("*") if p.is_file() and p.relative_to(model_dir).as_posix() not in known
    )


def _http_get(url: str, dest: Path, timeout: float) -> None:
    req = urllib.request.Request(url, headers={"User-Agent": "getup-bench"})
    with urllib.request.urlopen(req, timeout=timeout) as resp, open(dest, "wb") as f:
        shutil.copyfileobj(resp, f, 1 << 20)


def download_uhg(work: Path, manifest: dict, *, timeout: float = 120.0) -> tuple[Path, Path]:
    """Download the upstream tarball at the pinned commit into ``work`` and extract the manifest files.

    Git LFS pointers in the archive are replaced by their objects (media.githubusercontent.com).
    Returns (model folder, repository root) for :func:`_collect`.
    """
    tgz = work / "upstream.tar.gz"
    try:
        _http_get(UHG_TARBALL_URL, tgz, timeout)
    except (urllib.error.URLError, OSError, TimeoutError) as exc:
        raise AssetError(
            f"download of {UHG_TARBALL_URL} failed: {exc}.\n"
            f"Without network access, install from a local copy of the upstream folder {UHG_SUBDIR} "
            f"(or a checkout of github.com/{UHG_REPO} at {UHG_COMMIT}): getup-bench assets fetch uhg --from PATH"
        ) from exc
    root = work / "repo"
    wanted = {
        entry.get("upstream_path") or f"{UHG_SUBDIR}/{rel}": rel for rel, entry in manifest["files"].items()
    }
    try:
        with tarfile.open(tgz, "r:gz") as tar:
            for member in tar:
                inner = member.name.split("/", 1)[1] if "/" in member.name else ""
                if not member.isfile() or inner not in wanted:
                    continue
                rel = PurePosixPath(inner)
                if rel.is_absolute() or ".." in rel.parts:
                    continue
                dest = root / rel
                dest.parent.mkdir(parents=True, exist_ok=True)
                src = tar.extractfile(member)
                if src is not None:
                    dest.write_bytes(src.read())
    except (tarfile.TarError, OSError, EOFError) as exc:
        raise AssetError(f"the archive from {UHG_TARBALL_URL} is unreadable: {exc}") from exc
    for upstream in wanted:
        path = root / upstream
        if path.is_file() and is_lfs_pointer(path.read_bytes()):
            part = path.with_name(path.name + ".part")
            with contextlib.suppress(urllib.error.URLError, OSError, TimeoutError):  # else stays a pointer
                _http_get(LFS_MEDIA_URL.format(path=upstream), part, timeout)
                os.replace(part, path)
    return root / UHG_SUBDIR, root


def fetch_uhg(
    *, from_path: str | os.PathLike | None = None, force: bool = False, target: Path | None = None
) -> FetchReport:
    """Install the official models, verified against the manifest, into ``target`` (the user cache).

    Raises :class:`AssetError` listing every missing or corrupted file; the cache is then unchanged.
    """
    manifest = load_manifest()
    target = Path(target) if target is not None else uhg_dir()
    source = f"local {Path(from_path).expanduser().resolve()}" if from_path else f"download {UHG_TARBALL_URL}"
    record = read_install_record(target)
    if not force and record and record.get("manifest_sha256") == manifest_digest():
        missing = [r for r in record.get("files", {}) if not (target / r).is_file()]
        if not missing:
            return FetchReport(target, record.get("source", "?"), already_installed=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}-staging-", dir=target.parent))
    try:
        if from_path is not None:
            model_dir, repo_root = _resolve_source(Path(from_path))
        else:
            model_dir, repo_root = download_uhg(staging, manifest)
        accepted, errors, warnings = _collect(model_dir, repo_root, manifest)
        if errors:
            raise AssetError(
                f"{len(errors)} file(s) failed verification against {MANIFEST_PATH.name}; "
                f"nothing was installed:\n  - " + "\n  - ".join(errors)
            )
        tree = staging / "tree"
        for rel, data in accepted.items():
            dest = tree / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
        report = FetchReport(target, source, installed=len(accepted), warnings=warnings)
        report.ignored = _count_extras(model_dir, manifest)
        atomic_write_json(
            tree / INSTALL_RECORD,
            {
                "name": "uhg",
                "repo": UHG_REPO,
                "commit": UHG_COMMIT,
                "subdir": UHG_SUBDIR,
                "source": source,
                "installed_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                "manifest_sha256": manifest_digest(),
                "files": {rel: _sha256_bytes(data) for rel, data in accepted.items()},
                "warnings": warnings,
            },
        )
        _swap_into_place(tree, target, staging)
        return report
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _swap_into_place(tree: Path, target: Path, staging: Path) -> None:
    """Replace ``target`` by ``tree`` with renames; the old set is restored if the second rename fails."""
    old = staging / "old"
    if target.exists():
        os.replace(target, old)
    try:
        os.replace(tree, target)
    except OSError:
        if old.exists():
            os.replace(old, target)
        raise
