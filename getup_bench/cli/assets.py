"""``getup-bench assets``: install and inspect downloadable asset sets (the official UHG robots)."""

from __future__ import annotations

import argparse

from getup_bench.cli import CliError

ASSET_SETS = ("uhg",)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("assets", help="install and inspect asset sets (official robot models)")
    sub = parser.add_subparsers(dest="assets_command", metavar="ACTION")
    sub.required = True

    fetch = sub.add_parser("fetch", help="download (or copy) an asset set into the user cache, verified")
    fetch.add_argument("name", choices=ASSET_SETS, help="asset set: uhg = the 7 official UHG robot models")
    fetch.add_argument(
        "--from",
        dest="from_path",
        metavar="PATH",
        help="install from a local copy (the upstream model folder or a repository checkout)",
    )
    fetch.add_argument("--force", action="store_true", help="reinstall even if a verified set is installed")
    fetch.set_defaults(func=cmd_fetch)

    status = sub.add_parser("status", help="show what is installed")
    status.set_defaults(func=cmd_status)


def cmd_fetch(args: argparse.Namespace) -> int:
    from getup_bench.robots import assets

    try:
        report = assets.fetch_uhg(from_path=args.from_path, force=args.force)
    except assets.AssetError as exc:
        raise CliError(str(exc)) from exc
    if report.already_installed:
        print(f"uhg: already installed and verified in {report.target} (use --force to reinstall)")
        return 0
    for warning in report.warnings:
        print(f"warning: {warning}")
    extra = f"; {report.ignored} file(s) outside the manifest not installed" if report.ignored else ""
    print(
        f"uhg: installed {report.installed} verified file(s) into {report.target} from {report.source}{extra}"
    )
    print("robots: " + ", ".join(f"uhg:{r}" for r in assets.installed_robots(report.target)))
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    from getup_bench.robots import assets

    folder = assets.uhg_dir()
    record = assets.read_install_record(folder)
    if record is None:
        print(f"uhg: not installed (expected in {folder}); run `getup-bench assets fetch uhg`")
        return 0
    current = record.get("manifest_sha256") == assets.manifest_digest()
    print(f"uhg: {folder}")
    print(f"  upstream {record.get('repo')} @ {record.get('commit')} ({record.get('subdir')})")
    print(f"  source {record.get('source')}, installed {record.get('installed_at')}")
    print(
        f"  {len(record.get('files', {}))} files; manifest {'current' if current else 'OUTDATED: fetch --force'}"
    )
    for warning in record.get("warnings", []):
        print(f"  warning: {warning}")
    print("  robots: " + ", ".join(f"uhg:{r}" for r in assets.installed_robots(folder)))
    return 0
