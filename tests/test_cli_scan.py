"""``mppidock scan``: writes a PNG; bad input exits 2 with one line and writes nothing."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest
from PIL import Image

from mppidock.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_scan_writes_a_png(tmp_path, capsys):
    out = tmp_path / "plots" / "scan.png"
    assert main(["scan", "--pose", "4", "-5.5", "0.2", "--seed", "3", "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 20_000
    with Image.open(out) as img:
        assert img.width > 400 and img.height > 300
        # Not a blank canvas: several distinct colours (walls, hull, returns).
        assert len(img.convert("RGB").getcolors(maxcolors=1 << 20)) > 10
    msg = capsys.readouterr().out
    assert f"wrote {out}" in msg and "of 3600 beams returned" in msg
    assert [p.name for p in out.parent.iterdir()] == ["scan.png"]  # no temporary left over
    assert plt.get_fignums() == []  # the figure was closed


def test_scan_with_a_dock_pose_and_the_same_seed_is_reproducible(tmp_path):
    args = ["scan", "--pose", "0", "0", "-1.2", "--dock", "3", "-4", "2.0", "--seed", "9"]
    assert main([*args, "--out", str(tmp_path / "a.png")]) == 0
    assert main([*args, "--out", str(tmp_path / "b.png")]) == 0
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


@pytest.mark.parametrize("args,needle", [
    (["--pose", "nan", "0", "0"], "nan"),
    (["--pose", "1", "inf", "0"], "inf"),
    (["--pose", "1", "2"], "--pose"),
    (["--pose", "10", "-7", "0"], "overlaps an obstacle"),  # on the starboard wall
    (["--pose", "2", "-5", "0", "--dock", "0", "0", "nan"], "nan"),
    (["--pose", "2", "-5", "0", "--seed", "-1"], "seed must be a non-negative integer, got -1"),
    (["--pose", "2", "-5", "0", "--seed", "1.5"], "1.5"),
], ids=["nan-pose", "inf-pose", "short-pose", "on-wall", "nan-dock", "negative-seed",
        "float-seed"])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, needle):
    out = tmp_path / "scan.png"
    assert main(["scan", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mppidock: error:")
    assert needle in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_out_must_be_a_png(tmp_path, capsys):
    out = tmp_path / "scan.jpg"
    assert main(["scan", "--pose", "2", "-5", "0", "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--out must name a .png file" in lines[0] and "scan.jpg" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_missing_pose_is_a_usage_error(tmp_path, capsys):
    assert main(["scan", "--out", str(tmp_path / "scan.png")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--pose" in lines[0]
    assert list(tmp_path.iterdir()) == []
