"""`decentral run --video` options: resolution and camera."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from decentral.cli import main


def _run(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["decentral", "run", "-c", "ikpi-centralized", *args])
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    if code == 2 and "rendering is unavailable" in out.err and not os.environ.get("CI"):
        pytest.skip(out.err.strip())
    return code, out


def _frames(path):
    from PIL import Image, ImageSequence

    with Image.open(path) as gif:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]


def test_video_size_and_camera_options(monkeypatch, capsys, tmp_path):
    common = ("--target", "p2", "--duration", "0.1")
    code, _ = _run(monkeypatch, capsys, *common, "--video", "a.gif", "--video-size", "64x48")
    assert code == 0
    default = _frames(tmp_path / "a.gif")
    assert default[0].shape == (48, 64, 3)
    args = ("--video", "b.gif", "--video-size", "64x48", "--video-camera", "0,-60")
    code, _ = _run(monkeypatch, capsys, *common, *args)
    assert code == 0
    moved = _frames(tmp_path / "b.gif")
    assert np.abs(default[0].astype(int) - moved[0].astype(int)).mean() > 1
