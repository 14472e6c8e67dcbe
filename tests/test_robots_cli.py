"""`getup-bench assets fetch` (verified, atomic install) and `getup-bench robots list/show`."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import urllib.error
from pathlib import Path

import numpy as np
import pytest

from getup_bench.cli import main
from getup_bench.robots import assets


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv("GETUP_BENCH_CACHE", str(root))
    return root


def _tree_hashes(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _linked_copy(src: Path, dst: Path) -> Path:
    """A copy of the mirror made of symlinks (fast); replace a link to modify one file."""
    shutil.copytree(src, dst, copy_function=os.symlink)
    return dst


def test_fetch_from_local_copy_round_trip(cache, uhg_dir, capsys):
    assert main(["assets", "fetch", "uhg", "--from", str(uhg_dir)]) == 0
    out = capsys.readouterr().out
    assert "installed 164 verified file(s)" in out and "base_link.stl" in out  # warned, not installed
    target = cache / "assets" / "uhg"
    record = json.loads((target / assets.INSTALL_RECORD).read_text())
    manifest = assets.load_manifest()["files"]
    installed = _tree_hashes(target)
    installed.pop(assets.INSTALL_RECORD)
    assert installed == record["files"]
    assert all(manifest[rel]["sha256"] == sha for rel, sha in installed.items())
    # optional: bez2's torso mesh (Git LFS upstream) and the released policy (repository root)
    assert set(manifest) - set(installed) == {"meshes/bez2/base_link.stl", "crossq_live.onnx"}
    assert assets.installed_robots() == list(assets.UHG_ROBOTS)
    assert [p.name for p in (cache / "assets").iterdir()] == ["uhg"]  # no staging left behind
    # Installed robots load by name from the cache.
    from getup_bench.robots import load

    robot = load("uhg:bez1")
    assert robot.metadata["path"].startswith(str(target)) and robot.metadata["installed_from"].startswith(
        "local"
    )
    assert main(["assets", "fetch", "uhg", "--from", str(uhg_dir)]) == 0
    assert "already installed" in capsys.readouterr().out
    assert main(["assets", "status"]) == 0
    assert "manifest current" in capsys.readouterr().out


def test_corrupted_file_is_rejected_and_cache_unchanged(cache, uhg_dir, tmp_path, capsys):
    bad = _linked_copy(uhg_dir, tmp_path / "bad")
    victim = bad / "meshes" / "nugus" / "head_visual.stl"
    data = bytearray(victim.read_bytes())
    data[100] ^= 0xFF
    victim.unlink()
    victim.write_bytes(bytes(data))
    # Into an empty cache: nothing is installed.
    assert main(["assets", "fetch", "uhg", "--from", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "meshes/nugus/head_visual.stl: checksum mismatch" in err and "nothing was installed" in err
    assert not (cache / "assets" / "uhg").exists()
    # Over a good install: the good set stays, byte for byte.
    assert main(["assets", "fetch", "uhg", "--from", str(uhg_dir)]) == 0
    before = _tree_hashes(cache / "assets" / "uhg")
    assert main(["assets", "fetch", "uhg", "--from", str(bad), "--force"]) == 2
    assert _tree_hashes(cache / "assets" / "uhg") == before
    assert [p.name for p in (cache / "assets").iterdir()] == ["uhg"]


def test_missing_required_file_and_lfs_pointer_are_reported(cache, uhg_dir, tmp_path, capsys):
    bad = _linked_copy(uhg_dir, tmp_path / "bad")
    (bad / "wolfgang.xml").unlink()
    (bad / "meshes" / "bez1" / "torso.stl").unlink()
    (bad / "meshes" / "bez1" / "torso.stl").write_text(
        "version https://git-lfs.github.com/spec/v1\noid sha256:" + "0" * 64 + "\nsize 12\n"
    )
    assert main(["assets", "fetch", "uhg", "--from", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "2 file(s) failed verification" in err
    assert "wolfgang.xml: missing" in err and "torso.stl: is a Git LFS pointer" in err


def test_unknown_checksum_is_accepted_with_a_warning(cache, tmp_path, monkeypatch):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.xml").write_text("<mujoco/>")
    (src / "b.txt").write_text("hello")
    manifest = {
        "files": {
            "a.xml": {"sha256": hashlib.sha256(b"<mujoco/>").hexdigest(), "size": 9},
            "b.txt": {"sha256": None, "size": None},
        }
    }
    monkeypatch.setattr(assets, "load_manifest", lambda: manifest)
    report = assets.fetch_uhg(from_path=src)
    assert report.installed == 2
    assert any("b.txt: accepted unverified" in w for w in report.warnings)
    record = assets.read_install_record()
    assert record["files"]["b.txt"] == hashlib.sha256(b"hello").hexdigest()


def test_failed_download_suggests_from(cache, monkeypatch):
    def offline(url, dest, timeout):
        raise urllib.error.URLError("no network")

    monkeypatch.setattr(assets, "_http_get", offline)
    with pytest.raises(assets.AssetError, match="--from PATH"):
        assets.fetch_uhg()
    assert not (cache / "assets" / "uhg").exists()
    assert main(["assets", "fetch", "uhg"]) == 2


def test_robots_list_table(cache, uhg_dir, capsys):
    assert main(["robots", "list"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == [
        "name",
        "source",
        "DoF",
        "mass",
        "kg",
        "head",
        "height",
        "m",
        "note",
    ]
    assert "assets fetch uhg" in out  # not installed yet
    assert main(["assets", "fetch", "uhg", "--from", str(uhg_dir)]) == 0
    capsys.readouterr()
    assert main(["robots", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split() for line in lines[2:] if line.strip()}
    from getup_bench.robots import BUILTIN_ROBOTS

    assert set(BUILTIN_ROBOTS) <= set(rows)
    wolfgang = rows["uhg:wolfgang"]
    assert wolfgang[1] == "uhg" and wolfgang[2] == "20" and wolfgang[3] == "6.117" and wolfgang[4] == "0.764"
    assert "boxes" in " ".join(rows["uhg:bez2"])  # torso mesh missing from the mirror


def test_robots_show_describes_and_renders(tmp_path, uhg_dir, capsys):
    from getup_bench.robots.render import RenderError, select_backend

    try:
        select_backend()
    except RenderError as exc:
        pytest.skip(f"no headless OpenGL here: {exc}")
    out = tmp_path / "robot.png"
    scene = str(uhg_dir / "scene_wolfgang.xml")
    code = main(
        [
            "robots",
            "show",
            scene,
            "--name-map",
            "torso=imu,camera=head",
            "--out",
            str(out),
            "--width",
            "160",
            "--height",
            "120",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "left_knee" in text and "[-11.5, 160.4]" in text and "kp" in text and "6.1166 kg" in text
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (120, 160, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50 and img.std() > 10  # not a uniform colour
    lying = tmp_path / "lying.png"
    assert (
        main(
            [
                "robots",
                "show",
                scene,
                "--name-map",
                "torso=imu,camera=head",
                "--pose",
                "lying",
                "--out",
                str(lying),
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    assert not np.array_equal(np.asarray(Image.open(lying).convert("RGB")), img)


def test_robots_show_errors_are_user_errors(tmp_path, uhg_dir, capsys):
    scene = str(uhg_dir / "scene_bez2.xml")
    assert main(["robots", "show", scene, "--name-map", "torso=imu,camera=head"]) == 2
    assert "--primitive-substitutes" in capsys.readouterr().err
    assert (
        main(["robots", "show", scene, "--name-map", "torso=imu,camera=head", "--primitive-substitutes"]) == 0
    )
    assert "substitute: mesh base_link" in capsys.readouterr().out
    assert main(["robots", "show", str(uhg_dir / "scene_bez1.xml")]) == 2
    assert "missing sites: imu, head" in capsys.readouterr().err
    assert main(["robots", "show", scene, "--name-map", "oops"]) == 2


def test_download_extracts_the_model_folder_and_resolves_lfs(cache, uhg_dir, tmp_path, monkeypatch, capsys):
    """The codeload archive path, served from a local tarball: repo-root LICENSE, model folder, LFS pointer."""
    import tarfile

    top = f"unified-humanoid-getup-{assets.UHG_COMMIT}"
    tgz = tmp_path / "upstream.tar.gz"
    with tarfile.open(tgz, "w:gz", compresslevel=1) as tar:
        for p in sorted(uhg_dir.rglob("*")):
            rel = p.relative_to(uhg_dir).as_posix()
            if p.is_file() and rel != "LICENSE":
                tar.add(p, arcname=f"{top}/{assets.UHG_SUBDIR}/{rel}")
        tar.add(uhg_dir / "LICENSE", arcname=f"{top}/LICENSE")
        pointer = tmp_path / "pointer"
        entry = assets.load_manifest()["files"]["meshes/bez2/base_link.stl"]
        pointer.write_text(
            f"version https://git-lfs.github.com/spec/v1\noid sha256:{entry['sha256']}\nsize {entry['size']}\n"
        )
        tar.add(pointer, arcname=f"{top}/{assets.UHG_SUBDIR}/meshes/bez2/base_link.stl")
    urls: list[str] = []

    def fake_get(url, dest, timeout):
        urls.append(url)
        if url == assets.UHG_TARBALL_URL:
            shutil.copyfile(tgz, dest)
        else:  # the LFS object: this stand-in does not match the recorded oid
            Path(dest).write_bytes(b"solid not-the-torso\nendsolid\n")

    monkeypatch.setattr(assets, "_http_get", fake_get)
    assert main(["assets", "fetch", "uhg"]) == 0
    out = capsys.readouterr().out
    assert urls == [
        assets.UHG_TARBALL_URL,
        assets.LFS_MEDIA_URL.format(path=f"{assets.UHG_SUBDIR}/meshes/bez2/base_link.stl"),
    ]
    assert "base_link.stl: checksum mismatch" in out and "installed 164 verified file(s)" in out
    target = cache / "assets" / "uhg"
    assert (target / "LICENSE").read_bytes() == (uhg_dir / "LICENSE").read_bytes()
    assert not (target / "meshes" / "bez2" / "base_link.stl").exists()
    assert assets.read_install_record()["source"] == f"download {assets.UHG_TARBALL_URL}"


def test_unusable_gl_backend_is_a_clear_error(monkeypatch):
    from getup_bench.robots import render

    monkeypatch.setattr(render, "_selected", None)
    monkeypatch.setenv("MUJOCO_GL", "nonsense")
    with pytest.raises(render.RenderError, match="MUJOCO_GL=nonsense was requested") as info:
        render.select_backend()
    assert "egl" in str(info.value) and "osmesa" in str(info.value)


def test_robots_show_takes_readme_tokens_and_image_type_from_the_extension(tmp_path, capsys):
    from getup_bench.robots.render import RenderError, select_backend

    try:
        select_backend()
    except RenderError as exc:
        pytest.skip(f"no headless OpenGL here: {exc}")
    from PIL import Image

    for name, fmt in (("robot.jpg", "JPEG"), ("robot.webp", "WEBP"), ("robot.PNG", "PNG")):
        out = tmp_path / name
        assert main(["robots", "show", "OP3Rot", "--out", str(out), "--width", "64", "--height", "48"]) == 0
        assert Image.open(out).format == fmt
    assert "op3_rot" in capsys.readouterr().out
    assert main(["robots", "show", "Wolfgang", "--out", str(tmp_path / "x.gif")]) == 2
    assert "unknown image type" in capsys.readouterr().err and not (tmp_path / "x.gif").exists()
