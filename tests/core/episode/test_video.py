"""Episode videos: a real file with moving, non-blank frames; clear errors otherwise."""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

import decentral.episode.video as video
from decentral.errors import ConfigError


def _record(path, **kwargs):
    try:
        return video.record_episode(
            "ikpi-centralized", "p2", duration=1.0, path=path, fps=10, size=(160, 120), **kwargs
        )
    except ConfigError as exc:
        if "rendering is unavailable" in str(exc) and not os.environ.get("CI"):
            pytest.skip(str(exc))  # in CI a missing EGL fails the test
        raise


def _check_frames(frames):
    frames = np.asarray(frames)
    assert frames.shape[0] == 11 and frames.shape[1:] == (120, 160, 3)
    assert all(f.std() > 5 for f in frames)  # not a single colour
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1  # the robot moved


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None, reason="no imageio-ffmpeg")
def test_mp4_video_is_written_and_not_blank(tmp_path):
    import imageio.v3 as iio

    result, path = _record(tmp_path / "out" / "ep.mp4")
    assert path.is_file() and path.stat().st_size > 1000
    assert result.status == "ok" and result.trace.length == 21
    _check_frames(iio.imread(path))


def test_gif_video_is_written_and_not_blank(tmp_path):
    from PIL import Image, ImageSequence

    result, path = _record(tmp_path / "ep.gif")
    with Image.open(path) as gif:
        _check_frames([np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)])
    assert result.metrics["final_distance"] < result.metrics["initial_distance"]


def test_unknown_video_format_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"accepted: \.mp4, \.gif"):
        video.record_episode("ikpi-centralized", "p1", path=tmp_path / "ep.avi")


def test_missing_opengl_names_the_packages(tmp_path, monkeypatch):
    def broken(backend):
        raise OSError("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(video, "_gl_context_class", broken)
    with pytest.raises(ConfigError, match="apt-get install -y libegl1 libgl1-mesa-dri") as info:
        video.record_episode("ikpi-centralized", "p1", path=tmp_path / "ep.mp4")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "ep.mp4").exists()
