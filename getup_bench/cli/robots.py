"""``getup-bench robots``: list the available robots and describe or render one."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from getup_bench.cli import CliError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("robots", help="list, describe and render robots")
    sub = parser.add_subparsers(dest="robots_command", metavar="ACTION")
    sub.required = True

    lst = sub.add_parser("list", help="table of built-in and installed official robots")
    lst.set_defaults(func=cmd_list)

    show = sub.add_parser("show", help="describe a robot (built-in name, uhg:<robot> or MJCF path)")
    show.add_argument("name", help="built-in name, uhg:<robot>, or path to an MJCF file")
    show.add_argument("--out", metavar="IMAGE", help="also render an offscreen image to this .png/.jpg/.webp file")
    show.add_argument("--pose", choices=("nominal", "lying"), default="nominal", help="pose to render")
    show.add_argument("--width", type=int, default=640)
    show.add_argument("--height", type=int, default=480)
    show.add_argument(
        "--name-map",
        metavar="FROM=TO,...",
        help="rename model names to canonical ones (user MJCF), e.g. imu_site=imu,l_knee=left_knee",
    )
    show.add_argument(
        "--primitive-substitutes", action="store_true", help="replace meshes whose files are missing by boxes"
    )
    show.set_defaults(func=cmd_show)


@dataclass
class Row:
    name: str
    source: str
    dof: int
    mass: float
    head_height: float
    note: str = ""


def parse_name_map(text: str | None) -> dict[str, str] | None:
    """``"a=b,c=d"`` -> ``{"a": "b", "c": "d"}``."""
    if not text:
        return None
    out: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise CliError(f"--name-map: expected FROM=TO items separated by commas, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def _load(name: str, name_map=None, primitive_substitutes: bool = False):
    from getup_bench.robots import BUILTIN_ROBOTS
    from getup_bench.robots.loader import load
    from getup_bench.robots.robot import RobotModelError

    key = name.lower().replace("-", "_")  # README tokens (Wolfgang, OP3Rot) name the built-ins too
    token = {r.replace("_", ""): r for r in BUILTIN_ROBOTS}.get(key.replace("_", ""))
    if token is not None and not Path(name).exists():
        name = token
    try:
        return load(name, name_map=name_map, primitive_substitutes=primitive_substitutes)
    except (RobotModelError, ValueError) as exc:
        raise CliError(str(exc)) from exc


def collect_rows() -> list[Row]:
    """One row per built-in robot and per installed official robot."""
    from getup_bench.robots import BUILTIN_ROBOTS, assets, builtin, revisions
    from getup_bench.robots.loader import MissingAssetError, load
    from getup_bench.tasks.registry import VERSION_REVISIONS

    rows: list[Row] = []
    robots, notes = [], []
    for name in BUILTIN_ROBOTS:
        for rev in revisions(name):
            robots.append(builtin(name, rev))
            used = ", ".join(v for v, revs in VERSION_REVISIONS.items() if revs.get(name) == rev)
            note = f"{name}@{rev}, revision {rev}" + (f" (tasks {used})" if used else "")
            notes.append("" if rev == 1 else note)
    for r in assets.installed_robots():
        try:
            robots.append(load(f"uhg:{r}"))
            notes.append("")
        except MissingAssetError:
            robots.append(load(f"uhg:{r}", primitive_substitutes=True))
            notes.append("missing meshes replaced by boxes")
    for robot, note in zip(robots, notes, strict=True):
        rows.append(
            Row(robot.name, robot.source, robot.nu, robot.total_mass, robot.nominal_head_height, note)
        )
    return rows


def format_table(rows: list[Row]) -> str:
    header = ("name", "source", "DoF", "mass kg", "head height m", "note")
    cells = [header] + [
        (r.name, r.source, str(r.dof), f"{r.mass:.3f}", f"{r.head_height:.3f}", r.note) for r in rows
    ]
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    right = {2, 3, 4}
    lines = []
    for k, c in enumerate(cells):
        lines.append(
            "  ".join(
                v.rjust(w) if i in right else v.ljust(w)
                for i, (v, w) in enumerate(zip(c, widths, strict=True))
            ).rstrip()
        )
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def cmd_list(args: argparse.Namespace) -> int:
    from getup_bench.robots import assets

    print(format_table(collect_rows()))
    if not assets.installed_robots():
        print("\n(official UHG robots not installed: `getup-bench assets fetch uhg` adds uhg:<robot> rows)")
    return 0


def _deg(v: float) -> str:
    return f"{np.rad2deg(v):.1f}"


def describe(robot) -> str:
    """Human-readable description: actuators with ctrl ranges and gains, sites, mass, height."""
    m = robot.model
    lines = [
        f"{robot.name}  (source: {robot.source}"
        + (f", revision {robot.metadata['revision']})" if robot.metadata.get("revision") else ")"),
        f"  mass {robot.total_mass:.4f} kg; standing head height {robot.nominal_head_height:.4f} m; "
        f"nq {m.nq}, nv {m.nv}, nu {m.nu}; timestep {m.opt.timestep} s",
    ]
    if robot.metadata.get("path"):
        lines.append(f"  file: {robot.metadata['path']}")
    up = robot.metadata.get("upstream")
    if up:
        lines.append(f"  upstream: {up['repo']} @ {up['commit']} ({up['path']})")
    for sub in robot.metadata.get("primitive_substitutes", []):
        lines.append(f"  substitute: mesh {sub['mesh']} ({sub['file']}) -> box {sub['lo']}..{sub['hi']} m")
    lines.append(f"  actuators ({m.nu}):")
    rows = [("name", "joint", "ctrl deg", "kp", "kv", "force N·m")]
    for i in range(m.nu):
        a = m.actuator(i)
        joint = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.actuator_trnid[i, 0])) or "?"
        lo, hi = m.actuator_ctrlrange[i]
        ctrl = f"[{_deg(lo)}, {_deg(hi)}]"
        if not m.actuator_ctrllimited[i]:
            ctrl = f"{ctrl} not enforced" if hi > lo else "unlimited"
        flo, fhi = m.actuator_forcerange[i]
        force = (
            f"±{fhi:g}"
            if m.actuator_forcelimited[i] and flo == -fhi
            else (f"[{flo:g}, {fhi:g}]" if m.actuator_forcelimited[i] else "unlimited")
        )
        kp, kv = m.actuator_gainprm[i, 0], -m.actuator_biasprm[i, 2]
        rows.append((a.name, joint, ctrl, f"{kp:g}", f"{kv:g}", force))
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines += ["    " + "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    sites = []
    for i in range(m.nsite):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[i]))
        sites.append(f"{m.site(i).name} ({body})")
    lines.append(f"  sites ({m.nsite}): " + ", ".join(sites))
    sensors = [m.sensor(i).name for i in range(m.nsensor) if not m.sensor(i).name.startswith("gb_")]
    lines.append(f"  sensors: {', '.join(sensors)} (+ the benchmark gb_* block)")
    return "\n".join(lines)


def cmd_show(args: argparse.Namespace) -> int:
    robot = _load(args.name, parse_name_map(args.name_map), args.primitive_substitutes)
    print(describe(robot))
    if args.out:
        from getup_bench.robots.loader import lying_qpos
        from getup_bench.robots.render import RenderError, render_png

        qpos = lying_qpos(robot.model, robot.nominal_qpos) if args.pose == "lying" else robot.nominal_qpos
        try:
            path = render_png(robot, args.out, qpos=qpos, width=args.width, height=args.height)
        except RenderError as exc:
            raise CliError(str(exc)) from exc
        print(f"wrote {path}")
    return 0
