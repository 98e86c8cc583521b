"""Episode videos: run one episode and render it offscreen to MP4 (imageio-ffmpeg) or GIF.

The episode is the same as :func:`decentral.episode.runner.run_episode`
(it *is* that function, given
a world that renders a frame whenever the video clock is due). The camera follows the robot
and keeps the target in view; the target is the model's red mocap sphere and the
end-effector's path is drawn as a thin orange trail.

Rendering needs an OpenGL context: EGL by default (headless; Debian packages ``libegl1`` and
``libgl1-mesa-dri``), or whatever ``MUJOCO_GL`` names (``egl``, ``osmesa``, ``glfw``). The
context is made here, not by ``mujoco.Renderer``: mujoco reads ``MUJOCO_GL`` when imported,
which decentral does before this module could set it.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from decentral.control.interface import Team
from decentral.control.specs import build_team
from decentral.episode.runner import EpisodeResult, run_episode
from decentral.episode.world import World
from decentral.errors import ConfigError
from decentral.robot import mujoco_model as mjm
from decentral.robot import spec
from decentral.task.reach import CONTROL_DT as DEFAULT_CONTROL_DT
from decentral.task.targets import parse_target

APT_PACKAGES = "libegl1 libgl1-mesa-dri"
_TRAIL_RGBA = np.array([1.0, 0.55, 0.0, 1.0], dtype=np.float32)
_TRAIL_WIDTH = 0.008  # m
_TRAIL_STEP = 0.02  # m between trail points (each segment is a geom to draw)
#: the following camera's (azimuth, elevation) [deg]: behind-left of the robot, looking down
DEFAULT_CAMERA = (145.0, -28.0)
DEFAULT_SIZE = (320, 240)


def _gl_context_class(backend: str) -> Callable[[int, int], Any]:
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        GLContext = mujoco.GLContext
    return GLContext


class Offscreen:
    """An offscreen OpenGL renderer of ``model`` with a robot-following camera and a trail."""

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        azimuth: float = DEFAULT_CAMERA[0],
        elevation: float = DEFAULT_CAMERA[1],
    ) -> None:
        backend = os.environ.get("MUJOCO_GL", "egl").strip().lower()
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        try:
            self.gl = _gl_context_class(backend)(width, height)
            self.gl.make_current()
            self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        except Exception as exc:
            detail = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise ConfigError(
                f"offscreen rendering is unavailable (MUJOCO_GL={backend}: {detail}); "
                f"install EGL (apt-get install -y {APT_PACKAGES}) or set MUJOCO_GL"
            ) from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.context)
        self.model, self.width, self.height = model, width, height
        self.scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 5000)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # ~10x faster in software GL
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = float(azimuth), float(elevation)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.pixels = np.zeros((height, width, 3), dtype=np.uint8)
        self.base_body = model.body(spec.BASE_LINK).id

    def render(self, data: mujoco.MjData, target: np.ndarray, trail: list, text: str) -> np.ndarray:
        base = data.xpos[self.base_body]
        # follow the robot, leaning towards the target so that both stay in view
        self.camera.lookat[:] = 0.7 * (base + np.array([0, 0, 0.5])) + 0.3 * target
        self.camera.distance = 2.8 + 0.6 * float(np.linalg.norm((target - base)[:2]))
        self.gl.make_current()
        mujoco.mjv_updateScene(
            self.model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL.value,
            self.scene,
        )  # fmt: skip
        for start, end in itertools.pairwise(trail):
            if self.scene.ngeom >= self.scene.maxgeom:
                break
            geom = self.scene.geoms[self.scene.ngeom]
            mujoco.mjv_initGeom(
                geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                _TRAIL_RGBA,
            )  # fmt: skip
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, _TRAIL_WIDTH, start, end)
            self.scene.ngeom += 1
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_overlay(
            mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self.rect, text, "",
            self.context,
        )  # fmt: skip
        mujoco.mjr_readPixels(self.pixels, None, self.rect, self.context)
        return np.flipud(self.pixels).copy()

    def close(self) -> None:
        self.gl.make_current()
        self.context.free()
        self.gl.free()


def _wheeled_model():
    from decentral.robot.wheeled_model import build_wheeled_model

    return build_wheeled_model()


#: the MuJoCo model each filmable dynamics renders (the simulator is built on it)
_VIDEO_MODELS = {"kinematic": mjm.build_model, "wheeled": _wheeled_model}


class _RecordingWorld(World):
    """A world that hands a rendered frame to ``sink`` each time the video clock is due."""

    def __init__(
        self, condition, control_dt, renderer: Offscreen, fps: float, sink, dynamics: str
    ) -> None:
        super().__init__(condition, control_dt, dynamics, model=renderer.model)
        self.renderer, self.frame_dt, self.sink = renderer, 1.0 / fps, sink

    def reset(self, target, seed=0, base_pose=None, arm_q=None):
        result = super().reset(target, seed, base_pose, arm_q)
        self.trail = [result.true["ee_pos"]]
        self.next_frame = 0.0
        self._frames(result)
        return result

    def step(self, commands):
        result = super().step(commands)
        ee = result.true["ee_pos"]
        if np.linalg.norm(ee - self.trail[-1]) >= _TRAIL_STEP:
            self.trail.append(ee)
        self._frames(result)
        return result

    def _frames(self, result) -> None:
        frame = None
        while result.time >= self.next_frame - 1e-9:  # repeat frames if fps > 1 / control_dt
            if frame is None:
                distance = np.linalg.norm(result.true["ee_pos"] - self.target)
                text = f"t = {result.time:5.2f} s   d = {distance:.3f} m"
                frame = self.renderer.render(self.simulator.data, self.target, self.trail, text)
            self.sink(frame)
            self.next_frame += self.frame_dt


class _Writer:
    """Frames to ``.mp4`` (imageio-ffmpeg, streamed) or ``.gif`` (Pillow, at the end)."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps, self.frames = path, fps, []
        suffix = path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise ConfigError(f"video path {str(path)!r}: unknown format; accepted: .mp4, .gif")
        self.stream = None
        if suffix == ".mp4":
            try:
                import imageio.v2 as imageio
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise ConfigError(
                    "MP4 needs imageio and imageio-ffmpeg; pip install 'decentral[video]' "
                    "(or write a .gif)"
                ) from None
            self.open = lambda: imageio.get_writer(
                path, fps=fps, codec="libx264", quality=7, macro_block_size=2
            )

    def append(self, frame: np.ndarray) -> None:
        if self.path.suffix.lower() == ".gif":
            self.frames.append(frame)
            return
        if self.stream is None:  # opened on the first frame: no empty file if rendering fails
            self.stream = self.open()
        self.stream.append_data(frame)

    def close(self) -> None:
        if self.stream is not None:
            self.stream.close()
        elif self.frames:
            from PIL import Image

            first, *rest = (Image.fromarray(f) for f in self.frames)
            first.save(
                self.path, save_all=True, append_images=rest, duration=1000 / self.fps, loop=0
            )


def record_episode(
    team: str | Team,
    target: str | Any,
    condition: str = "nominal",
    seed: int = 0,
    duration: float = 10.0,
    control_dt: float = DEFAULT_CONTROL_DT,
    path: str | Path = "episode.mp4",
    fps: float = 20,
    size: tuple[int, int] = DEFAULT_SIZE,
    success_tol: float | None = None,
    camera: tuple[float, float] = DEFAULT_CAMERA,
    dynamics: str = "kinematic",
) -> tuple[EpisodeResult, Path]:
    """Run one episode of ``team`` (a Team or controller spec) reaching ``target`` (``"p1"``,
    ``"x,y,z"`` or three numbers) and write its video to ``path`` (``.mp4`` or ``.gif``).

    ``size``: ``(width, height)`` in pixels; ``camera``: ``(azimuth, elevation)`` in degrees
    of the camera that follows the robot (azimuth 0 looks along +x, 90 along +y; a negative
    elevation looks down)."""
    width, height = (int(v) for v in size)
    if not (16 <= width <= 4096 and 16 <= height <= 4096) or fps <= 0:
        raise ConfigError(f"video size {size} and fps {fps}: need 16..4096 pixels and fps > 0")
    azimuth, elevation = (float(v) for v in camera)
    if not (np.isfinite(azimuth) and -90 < elevation < 90):
        raise ConfigError(
            f"video camera {camera}: azimuth finite, elevation between -90 and 90 degrees"
        )
    team = build_team(team) if isinstance(team, str) else team
    xyz = parse_target(target)[1] if isinstance(target, str) else np.asarray(target, dtype=float)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = _Writer(path, fps)
    model = _VIDEO_MODELS[dynamics]() if dynamics in _VIDEO_MODELS else None
    if model is None:
        raise ConfigError(
            f"video of dynamics {dynamics!r} is not supported; accepted: {', '.join(_VIDEO_MODELS)}"
        )
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.6
    renderer = Offscreen(model, width, height, azimuth, elevation)
    try:
        world = _RecordingWorld(condition, control_dt, renderer, fps, writer.append, dynamics)
        extra = {} if success_tol is None else {"success_tol": success_tol}
        result = run_episode(
            team, xyz, condition, seed=seed, duration=duration, control_dt=control_dt,
            world=world, **extra,
        )  # fmt: skip
    finally:
        renderer.close()
        writer.close()
    return result, path
