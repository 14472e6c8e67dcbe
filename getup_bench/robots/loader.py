"""Load official (UHG) and user MJCF robots into the canonical :class:`Robot` contract.

``load("uhg:wolfgang")`` loads an upstream model from the installed asset set
(``getup-bench assets fetch uhg``); ``load("my_robot.xml", name_map={...})`` loads any MJCF whose
names can be mapped onto the canonical ones; a built-in name (``load("wolfgang_like")``) is passed to
:func:`getup_bench.robots.builtin`.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from getup_bench.robots import assets
from getup_bench.robots.robot import (
    FLOOR_GEOM,
    REQUIRED_ACTUATORS,
    REQUIRED_SENSORS,
    REQUIRED_SITES,
    Robot,
    RobotModelError,
    contract_problems,
)

UHG_PREFIX = "uhg:"
UHG_ROBOTS: tuple[str, ...] = assets.UHG_ROBOTS

# Upstream -> canonical names, per robot. Checked against robot-figures.json and the models: all 7 name
# their 18/20 actuators exactly like the canonical ones (actuator name == joint name) and carry the sites
# trunk, torso (gyro + accelerometer), camera (head point), left_foot and right_foot.
UHG_NAME_MAPS: dict[str, dict[str, str]] = {
    "bez1": {"torso": "imu", "camera": "head"},
    "op3_rot": {"torso": "imu", "camera": "head"},
    "bez2": {"torso": "imu", "camera": "head"},
    "bez3": {"torso": "imu", "camera": "head"},
    "sigmaban": {"torso": "imu", "camera": "head"},
    "wolfgang": {"torso": "imu", "camera": "head"},
    "nugus": {"torso": "imu", "camera": "head"},
}

# Boxes (lo, hi corners in the geom's body frame, m) substituting meshes a mirror is known to lack.
# bez2 torso: the placeholder of the reference measurements (uhg-spec §13, robot-figures.json notes).
UHG_PLACEHOLDER_BOXES: dict[
    tuple[str, str], tuple[tuple[float, float, float], tuple[float, float, float]]
] = {
    ("bez2", "base_link"): ((-0.070, -0.070, -0.105), (0.050, 0.070, 0.070)),
}

FETCH_HINT = (
    "install the complete upstream asset set with `getup-bench assets fetch uhg` "
    "(or `--from PATH` for a local copy), or load with primitive_substitutes=True "
    "(CLI: --primitive-substitutes) "
    "to replace each missing mesh by a box"
)


class MissingAssetError(RobotModelError, FileNotFoundError):
    """A model file or one of its meshes is missing; the message names the files and the fix.

    ``missing_meshes``: the missing mesh files (empty when the model file itself is missing)."""

    def __init__(self, message: str, missing_meshes: tuple[Path, ...] = ()):
        super().__init__(message)
        self.missing_meshes = tuple(missing_meshes)


@dataclass(frozen=True)
class Substitution:
    """One missing mesh replaced by a box (recorded in ``robot.metadata['primitive_substitutes']``)."""

    mesh: str
    file: str
    body: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    basis: str  # "placeholder" (known box) | "inertia" (equivalent-inertia box of the body)


def load(
    name_or_path: str | os.PathLike,
    *,
    name_map: Mapping[str, str] | None = None,
    assets_dir: str | os.PathLike | None = None,
    primitive_substitutes: bool = False,
) -> Robot:
    """Load ``"uhg:<robot>"``, a built-in robot name (``"bez2@2"``: its revision 2), or an MJCF file
    path as a standardized Robot.

    ``name_map`` renames the model's actuators, sites, sensors (and the floor geom) to the canonical
    names, e.g. ``{"imu_site": "imu", "l_knee": "left_knee"}``. ``assets_dir`` is the folder holding the
    upstream ``scene_<robot>.xml`` files (default: the installed asset set). With
    ``primitive_substitutes`` every mesh whose file is missing becomes a box instead of an error.
    """
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and text.startswith(UHG_PREFIX):
        return load_uhg(
            text[len(UHG_PREFIX) :],
            assets_dir=assets_dir,
            name_map=name_map,
            primitive_substitutes=primitive_substitutes,
        )
    if isinstance(name_or_path, str) and not text.lower().endswith(".xml"):
        from getup_bench.robots import BUILTIN_ROBOTS as builtins
        from getup_bench.robots import builtin

        base, at, rev = text.partition("@")
        if base in builtins and (not at or rev.isdigit()):
            if name_map or primitive_substitutes:
                raise ValueError(f"name_map/primitive_substitutes do not apply to built-in robot {text!r}")
            return builtin(base, int(rev) if at else None)
        if not Path(text).exists():
            known = ", ".join([*builtins, *(UHG_PREFIX + r for r in UHG_ROBOTS)])
            raise MissingAssetError(f"unknown robot {text!r}: not a file; known robots: {known}")
    return load_mjcf(name_or_path, name_map=name_map, primitive_substitutes=primitive_substitutes)


def load_uhg(
    robot: str,
    *,
    assets_dir: str | os.PathLike | None = None,
    name_map: Mapping[str, str] | None = None,
    primitive_substitutes: bool = False,
) -> Robot:
    """Load the official upstream model ``robot`` (one of :data:`UHG_ROBOTS`), standardized."""
    if robot not in UHG_ROBOTS:
        raise RobotModelError(f"unknown official robot {robot!r}; choose one of: {', '.join(UHG_ROBOTS)}")
    folder = Path(assets_dir) if assets_dir is not None else assets.uhg_dir()
    scene = folder / f"scene_{robot}.xml"
    if not scene.exists():
        where = "in " + str(folder) if assets_dir is not None else "installed"
        raise MissingAssetError(
            f"official model {UHG_PREFIX}{robot} is not {where} ({scene} is missing); "
            "run `getup-bench assets fetch uhg` (or `getup-bench assets fetch uhg --from PATH`)"
        )
    mapping = dict(UHG_NAME_MAPS[robot])
    mapping.update(name_map or {})
    boxes = {mesh: box for (r, mesh), box in UHG_PLACEHOLDER_BOXES.items() if r == robot}
    install = assets.read_install_record(folder)
    meta = {
        "upstream": {"repo": assets.UHG_REPO, "commit": assets.UHG_COMMIT, "path": assets.UHG_SUBDIR},
        "installed_from": install.get("source") if install else None,
    }
    rob = load_mjcf(
        scene,
        name=UHG_PREFIX + robot,
        source="uhg",
        name_map=mapping,
        primitive_substitutes=primitive_substitutes,
        placeholder_boxes=boxes,
        metadata=meta,
    )
    manifest = assets.load_manifest()["files"]
    mismatched = sorted(
        rel
        for rel, sha in rob.metadata["files"].items()
        if rel in manifest and manifest[rel]["sha256"] not in (None, sha)
    )
    rob.metadata["matches_manifest"] = not mismatched and all(r in manifest for r in rob.metadata["files"])
    if mismatched:
        rob.metadata["files_differing_from_manifest"] = mismatched
    return rob


def load_mjcf(
    path: str | os.PathLike,
    *,
    name: str | None = None,
    source: str = "user",
    name_map: Mapping[str, str] | None = None,
    primitive_substitutes: bool = False,
    placeholder_boxes: Mapping[str, tuple] | None = None,
    metadata: dict | None = None,
) -> Robot:
    """Load any MJCF file as a Robot; every contract violation is reported in one error."""
    path = Path(path).resolve()
    if not path.is_file():
        raise MissingAssetError(f"model file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError for parse errors and missing includes
        raise RobotModelError(f"cannot parse {path}: {exc}") from exc
    renamed = apply_name_map(spec, name_map or {})
    problems = contract_problems(spec)
    if problems:
        raise RobotModelError(_contract_message(path, spec, problems, bool(name_map)))

    missing = missing_mesh_files(spec)
    subs: list[Substitution] = []
    if missing and not primitive_substitutes:
        lines = "\n  - ".join(str(p) for p in missing.values())
        raise MissingAssetError(
            f"{path.name}: {len(missing)} mesh file(s) missing:\n  - {lines}\nFix: {FETCH_HINT}.",
            missing_meshes=tuple(missing.values()),
        )
    if missing:
        subs = substitute_missing_meshes(spec, missing, placeholder_boxes or {})
    massless_mesh_inertia_to_shell(spec)

    meta = dict(metadata or {})
    meta.update(
        path=str(path),
        files=file_hashes(path, spec, exclude=set(missing.values())),
        name_map=renamed,
    )
    if subs:
        meta["primitive_substitutes"] = [asdict(s) for s in subs]
    try:
        robot = Robot.from_spec(spec, name or path.stem, source, metadata=meta)
    except RobotModelError:
        raise
    except Exception as exc:  # compile errors
        raise RobotModelError(f"cannot compile {path}: {exc}") from exc
    robot.nominal_qpos = standing_qpos(robot.model, robot.nominal_qpos)
    return robot


def apply_name_map(spec: mujoco.MjSpec, name_map: Mapping[str, str]) -> dict[str, str]:
    """Rename actuators, sites, sensors and (to ``floor`` only) geoms; fix sensor references.

    Returns the renames applied. Renaming an MjSpec element does not update sensors that reference it
    by name, so their ``objname``/``refname`` are rewritten here.
    """
    applied: dict[str, str] = {}
    site_t, act_t = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_ACTUATOR
    renames: dict[int, dict[str, str]] = {int(site_t): {}, int(act_t): {}}
    groups = (
        ("actuator", spec.actuators, act_t),
        ("site", spec.sites, site_t),
        ("sensor", spec.sensors, None),
    )
    for kind, items, objtype in groups:
        taken = {it.name for it in items}
        for it in items:
            new = name_map.get(it.name)
            if not new or new == it.name:
                continue
            if new in taken and new not in name_map:
                raise RobotModelError(f"name_map renames {kind} {it.name!r} to {new!r}, which already exists")
            if objtype is not None:
                renames[int(objtype)][it.name] = new
            applied[it.name] = new
            it.name = new
    for g in spec.geoms:
        if name_map.get(g.name) == FLOOR_GEOM:
            applied[g.name] = FLOOR_GEOM
            g.name = FLOOR_GEOM
    for s in spec.sensors:
        table = renames.get(int(s.objtype))
        if table and s.objname in table:
            s.objname = table[s.objname]
        table = renames.get(int(s.reftype))
        if table and s.refname in table:
            s.refname = table[s.refname]
    return applied


def _contract_message(path: Path, spec: mujoco.MjSpec, problems: list[str], had_map: bool) -> str:
    have = lambda items: ", ".join(sorted(i.name for i in items if i.name)) or "(none)"  # noqa: E731
    lines = [f"{path.name} does not satisfy the robot contract:", *(f"  - {p}" for p in problems)]
    lines += [
        f"The model has actuators: {have(spec.actuators)}",
        f"           sites: {have(spec.sites)}",
        f"           sensors: {have(spec.sensors)}",
        "Required: actuators "
        + ", ".join(REQUIRED_ACTUATORS)
        + "; sites "
        + ", ".join(REQUIRED_SITES)
        + "; sensors "
        + ", ".join(REQUIRED_SENSORS)
        + f" (on site 'imu'); a plane geom '{FLOOR_GEOM}'.",
        ("Extend" if had_map else "Pass")
        + " name_map={'<model name>': '<canonical name>', ...} to map the model's names "
        "(CLI: --name-map model=canonical,...).",
    ]
    return "\n".join(lines)


def _mesh_path(spec: mujoco.MjSpec, mesh: mujoco.MjsMesh) -> Path:
    """Where MuJoCo looks for ``mesh``'s file: ``<model dir>/<meshdir>/<file>`` unless absolute.

    When the file is missing, MuJoCo's parser rewrites ``mesh.file`` to ``<model dir>/<file>`` (absolute);
    that form is mapped back so the reported path is the one that must be provided.
    """
    base = Path(spec.modelfiledir).resolve()
    file = Path(mesh.file)
    if file.is_absolute():
        if file.is_file():
            return file
        try:
            file = file.relative_to(base)
        except ValueError:
            return file
    return (base / (spec.meshdir or "") / file).resolve()


def missing_mesh_files(spec: mujoco.MjSpec) -> dict[str, Path]:
    """Mesh name -> expected path for every file-backed mesh whose file does not exist."""
    return {m.name: p for m in spec.meshes if m.file and not (p := _mesh_path(spec, m)).is_file()}


def substitute_missing_meshes(
    spec: mujoco.MjSpec, missing: Mapping[str, Path], boxes: Mapping[str, tuple]
) -> list[Substitution]:
    """Replace every geom using a missing mesh by a box (known placeholder, else the equivalent-inertia
    box of its body, in the body frame); delete the mesh assets."""
    subs: list[Substitution] = []
    for g in list(spec.geoms):
        mesh = g.meshname
        if g.type != mujoco.mjtGeom.mjGEOM_MESH or mesh not in missing:
            continue
        body = g.parent
        if mesh in boxes:
            lo, hi = (np.asarray(v, float) for v in boxes[mesh])
            quat, basis = np.array([1.0, 0.0, 0.0, 0.0]), "placeholder"
        else:
            lo, hi, quat = _inertia_box(body, mesh)
            basis = "inertia"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.meshname = ""
        g.size = 0.5 * (hi - lo)
        g.pos = 0.5 * (hi + lo)
        g.quat = quat
        rel = os.path.relpath(missing[mesh], spec.modelfiledir)
        subs.append(Substitution(mesh, rel, body.name, _tup(lo), _tup(hi), basis))
    for m in [m for m in spec.meshes if m.name in missing]:
        spec.delete(m)
    return subs


def _tup(v: np.ndarray) -> tuple[float, float, float]:
    return (round(float(v[0]), 6), round(float(v[1]), 6), round(float(v[2]), 6))


def _inertia_box(body: mujoco.MjsBody, mesh: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The uniform box with the body's mass and inertia: ``(ipos - half, ipos + half, quat)``.

    The box is centred on the body's centre of mass and rotated by ``quat`` (its principal frame).
    """
    if not body.explicitinertial or body.mass <= 0:
        raise RobotModelError(
            f"cannot size a box for missing mesh {mesh!r}: body {body.name!r} has no explicit <inertial>; "
            + FETCH_HINT
        )
    full = np.asarray(body.fullinertia, float)
    if np.isnan(full[0]):
        diag, quat = np.asarray(body.inertia, float), np.asarray(body.iquat, float)
    else:
        mat = np.array(
            [[full[0], full[3], full[4]], [full[3], full[1], full[5]], [full[4], full[5], full[2]]]
        )
        diag, vecs = np.linalg.eigh(mat)
        if np.linalg.det(vecs) < 0:
            vecs[:, 0] *= -1
        rot = np.zeros(4)
        mujoco.mju_mat2Quat(rot, vecs.flatten())
        frame = np.zeros(4)
        mujoco.mju_mulQuat(frame, np.asarray(body.iquat, float), rot)
        quat = frame
    ixx, iyy, izz = diag
    half = np.sqrt(
        np.maximum(
            3.0 / (2.0 * body.mass) * np.array([iyy + izz - ixx, ixx + izz - iyy, ixx + iyy - izz]), 1e-8
        )
    )
    centre = np.asarray(body.ipos, float)
    return centre - half, centre + half, quat


def massless_mesh_inertia_to_shell(spec: mujoco.MjSpec) -> list[str]:
    """Give meshes used only by zero-density geoms shell inertia (mass-neutral).

    MuJoCo >= 3.3 rejects near-zero-volume meshes when computing their (unused) volume inertia, which
    breaks nugus' foot visual mesh; such geoms contribute no mass, so shell inertia changes nothing.
    """
    uses: dict[str, list[float]] = {}
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            uses.setdefault(g.meshname, []).append(g.density)
    names = [n for n, dens in uses.items() if all(d == 0 for d in dens)]
    for m in spec.meshes:
        if m.name in names:
            m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    return names


_INCLUDE = re.compile(r"""<include\s+file\s*=\s*["']([^"']+)["']""")


def _included_files(xml: Path, seen: set[Path] | None = None) -> list[Path]:
    """``xml`` and every file it <include>s, recursively (MuJoCo's tolerant parser accepts XML that
    ElementTree rejects, so includes are found textually; commented-out ones are skipped)."""
    seen = seen if seen is not None else set()
    if xml in seen or not xml.is_file():
        return []
    seen.add(xml)
    out = [xml]
    text = re.sub(r"<!--.*?-->", "", xml.read_text(errors="replace"), flags=re.S)
    for inc in _INCLUDE.findall(text):
        out += _included_files((xml.parent / inc).resolve(), seen)
    return out


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_hashes(model: Path, spec: mujoco.MjSpec, exclude: set[Path] = frozenset()) -> dict[str, str]:
    """sha256 of the model file, its includes and its mesh files, keyed by path relative to the model."""
    root = model.parent
    files = _included_files(model) + [
        p for m in spec.meshes if m.file and (p := _mesh_path(spec, m)) not in exclude and p.is_file()
    ]
    out: dict[str, str] = {}
    for p in files:
        rel = os.path.relpath(p, root)
        out.setdefault(Path(rel).as_posix(), sha256_file(p))
    return out


def _geom_lowest_z(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """Lowest world z of geom ``g`` (exact for primitives, vertex-exact for meshes)."""
    z, rz, size = data.geom_xpos[g, 2], data.geom_xmat[g].reshape(3, 3)[2], model.geom_size[g]
    t = model.geom_type[g]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_SPHERE:
        return z - size[0]
    if t == G.mjGEOM_CAPSULE:
        return z - size[0] - size[1] * abs(rz[2])
    if t == G.mjGEOM_CYLINDER:
        return z - size[1] * abs(rz[2]) - size[0] * np.sqrt(max(0.0, 1 - rz[2] ** 2))
    if t == G.mjGEOM_BOX:
        return z - float(np.abs(rz) @ size)
    if t == G.mjGEOM_ELLIPSOID:
        return z - float(np.sqrt(((rz * size) ** 2).sum()))
    if t == G.mjGEOM_MESH:
        mid = model.geom_dataid[g]
        a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        return z + float((model.mesh_vert[a : a + n] @ rz).min())
    return z - float(np.abs(rz) @ model.geom_aabb[g, 3:])


def robot_geoms(model: mujoco.MjModel, colliding: bool = False) -> np.ndarray:
    """Ids of the geoms attached to bodies other than the world (only those that collide, if asked)."""
    mask = model.geom_bodyid > 0
    if colliding:
        mask &= (model.geom_contype | model.geom_conaffinity) != 0
    return np.flatnonzero(mask)


def standing_qpos(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """``qpos`` with the free root joint raised/lowered so the lowest robot geom touches z = 0."""
    if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        return qpos
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    geoms = robot_geoms(model, colliding=True)
    if geoms.size == 0:
        geoms = robot_geoms(model)
    if geoms.size == 0:
        return qpos
    low = min(_geom_lowest_z(model, data, g) for g in geoms)
    out = np.array(qpos, float)
    out[model.jnt_qposadr[0] + 2] -= low
    return out


def lying_qpos(model: mujoco.MjModel, qpos: np.ndarray, pitch: float = -np.pi / 2) -> np.ndarray:
    """``qpos`` with the root pitched by ``pitch`` (default: on its back) and lowered onto z = 0."""
    if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        return qpos
    out = np.array(qpos, float)
    a = model.jnt_qposadr[0]
    turn = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, turn, out[a + 3 : a + 7])
    out[a + 3 : a + 7] = quat
    return standing_qpos(model, out)
