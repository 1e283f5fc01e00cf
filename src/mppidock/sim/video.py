"""Episode videos rendered by PyBullet's software renderer (TinyRenderer).

Frames come from :func:`render_frame`: a *chase* camera behind and above the vessel, a *top*
view looking straight down on the vessel and the dock (world +x to the right, +y up), or
*both* side by side. Rendering always uses ``p.ER_TINY_RENDERER`` with explicit
``computeViewMatrix`` / ``computeProjectionMatrixFOV`` matrices: in a headless ``DIRECT``
client the OpenGL renderer returns blank frames.

:class:`VideoRecorder` collects frames and writes a ``.gif`` (Pillow) or ``.mp4``
(``imageio-ffmpeg``, the ``video`` extra: ``pip install mppidock[video]``). The file is written
atomically: to a temporary file in the target's folder, then ``os.replace``.

Example
-------
>>> backend = PyBulletBackend(world)                       # doctest: +SKIP
>>> with VideoRecorder.from_backend(backend, "run.gif", camera="both") as rec:
...     for state in states:                                # (6,) each
...         rec.add_frame(state)
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from mppidock.config import LidarConfig, VesselParams
from mppidock.world.geometry import World

CAMERAS = ("chase", "top", "both")
FORMATS = (".gif", ".mp4")

#: Chase camera: this far behind the hull center [m], this high [m], aimed this far ahead [m].
CHASE_BACK_M = 5.0
CHASE_UP_M = 2.5
CHASE_AHEAD_M = 4.0
CHASE_FOV_DEG = 60.0
#: Top view: vertical field of view [deg] and least half-extent of the view [m].
TOP_FOV_DEG = 45.0
TOP_MIN_HALF_M = 6.0

_LIGHT_DIR = [0.4, -0.3, 1.0]


def _view(p, client: int, eye, target, up, fov_deg: float, width: int, height: int,
          far: float) -> np.ndarray:
    view = p.computeViewMatrix(cameraEyePosition=list(eye), cameraTargetPosition=list(target),
                               cameraUpVector=list(up), physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(fov=fov_deg, aspect=width / height, nearVal=0.1,
                                        farVal=far, physicsClientId=client)
    out = p.getCameraImage(width, height, viewMatrix=view, projectionMatrix=proj,
                           renderer=p.ER_TINY_RENDERER, lightDirection=_LIGHT_DIR, shadow=0,
                           flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
    rgba = np.asarray(out[2], dtype=np.uint8).reshape(out[1], out[0], 4)
    return np.ascontiguousarray(rgba[:, :, :3])


def _chase(backend, pose: np.ndarray, width: int, height: int) -> np.ndarray:
    x, y, psi = pose
    c, s = math.cos(psi), math.sin(psi)
    eye = (x - CHASE_BACK_M * c, y - CHASE_BACK_M * s, CHASE_UP_M)
    target = (x + CHASE_AHEAD_M * c, y + CHASE_AHEAD_M * s, 0.0)
    return _view(backend.p, backend.client, eye, target, (0.0, 0.0, 1.0), CHASE_FOV_DEG,
                 width, height, far=200.0)


def _top(backend, pose: np.ndarray, width: int, height: int) -> np.ndarray:
    dock = backend.world.dock
    center = (np.array([dock.x, dock.y]) + pose[:2]) / 2
    dist = float(np.hypot(*(pose[:2] - [dock.x, dock.y])))
    half = max(TOP_MIN_HALF_M, 0.6 * dist + 0.5 * max(dock.width, dock.depth) + 1.0)
    # The view must show +-half in both directions: the narrower image side sets the height.
    fov = math.radians(TOP_FOV_DEG)
    half_v = half * max(1.0, height / width)
    z = half_v / math.tan(fov / 2)
    eye = (center[0], center[1], z)
    target = (center[0], center[1], 0.0)
    return _view(backend.p, backend.client, eye, target, (0.0, 1.0, 0.0), TOP_FOV_DEG,
                 width, height, far=z + 10.0)


def render_frame(backend, state, camera: str = "chase", width: int = 480,
                 height: int = 360) -> np.ndarray:
    """Render one frame of ``backend``'s scene with the hull at ``state``.

    Parameters
    ----------
    backend : PyBulletBackend
        Its client renders; its hull is moved to ``state`` (``backend.sync``).
    state : array_like, shape (6,) or (3,)
        Vessel state ``[x, y, psi, u, v, r]`` (only the pose is used).
    camera : {"chase", "top", "both"}
        ``"both"`` puts chase (left) and top (right) side by side.
    width, height : int
        Size of one view [px].

    Returns
    -------
    ndarray, shape (height, width, 3) or (height, 2 * width, 3) for ``"both"``, uint8
    """
    _check_camera(camera)
    _check_size(width, height)
    state = np.asarray(state, dtype=float).reshape(-1)
    if state.shape[0] < 3 or not np.all(np.isfinite(state[:3])):
        raise ValueError(f"state must start with a finite pose (x, y, psi), got {state!r}")
    backend.sync(state, None)
    pose = state[:3]
    if camera == "chase":
        return _chase(backend, pose, width, height)
    if camera == "top":
        return _top(backend, pose, width, height)
    return np.hstack([_chase(backend, pose, width, height), _top(backend, pose, width, height)])


def _check_camera(camera: str) -> None:
    if camera not in CAMERAS:
        raise ValueError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")


def _check_size(width: int, height: int) -> None:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 16:
            raise ValueError(f"{name} must be an integer >= 16 [px], got {v!r}")


def _stamp(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` drawn in its top-left corner (black on a white box)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame, mode="RGB")
    draw = ImageDraw.Draw(img)
    x0, y0, x1, y1 = draw.textbbox((4, 3), text)
    draw.rectangle((x0 - 2, y0 - 2, x1 + 2, y1 + 2), fill=(255, 255, 255))
    draw.text((4, 3), text, fill=(0, 0, 0))
    return np.asarray(img)


def _mp4_writer_module():
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg


class VideoRecorder:
    """Collect rendered frames of an episode and write them to ``path`` on :meth:`close`.

    Parameters
    ----------
    world : World
        The scene (ignored when ``backend`` is given: the backend's world is used).
    path : str or Path
        Output file, ``.gif`` (Pillow) or ``.mp4`` (needs the ``video`` extra).
    camera : {"chase", "top", "both"}
        View; ``"both"`` makes frames ``2 * width`` wide.
    width, height : int
        Size of one view [px] (even numbers for ``.mp4``).
    fps : float
        Playback frame rate [frames/s].
    backend : PyBulletBackend, optional
        Reuse this backend's client (not closed by the recorder). Without it the recorder
        builds and owns a headless :class:`~mppidock.sim.pybullet_backend.PyBulletBackend`.
    vessel, lidar : optional
        Passed to the backend the recorder builds.
    stride : int
        Keep every ``stride``-th :meth:`add_frame` call (1 keeps all).

    Raises
    ------
    ValueError
        On an unknown camera or extension, a bad size, fps or stride.
    RuntimeError
        For ``.mp4`` when ``imageio-ffmpeg`` is not installed.

    Notes
    -----
    Pillow merges identical consecutive GIF frames into one (adding up their durations, so
    playback timing is kept): a vessel at rest gives fewer frames in the file than
    :attr:`frame_count` unless :meth:`add_frame` stamps the time. A GIF keeps its frames in
    memory until :meth:`close`, palettised (one byte a pixel, about 170 kB a 480 x 360 view;
    1500 frames of ``"both"`` ~ 520 MB: use ``stride`` or ``.mp4`` for long episodes); an MP4
    is streamed to its temporary file as frames arrive.
    """

    def __init__(self, world: World | None, path, camera: str = "chase", width: int = 480,
                 height: int = 360, fps: float = 10.0, *, backend=None,
                 vessel: VesselParams | None = None, lidar: LidarConfig | None = None,
                 stride: int = 1) -> None:
        _check_camera(camera)
        _check_size(width, height)
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
        if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
            raise ValueError(f"stride must be an integer >= 1, got {stride!r}")
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in FORMATS:
            raise ValueError(
                f"video file must end in {' or '.join(FORMATS)}, got {str(self.path)!r}"
            )
        self._ffmpeg = None
        if self.suffix == ".mp4":
            self._ffmpeg = _mp4_writer_module()
            if self._ffmpeg is None:
                raise RuntimeError(
                    "writing .mp4 needs imageio-ffmpeg; install the video extra: "
                    "pip install mppidock[video] (or write a .gif instead)"
                )
            if width % 2 or height % 2:
                raise ValueError(f"an .mp4 needs an even width and height, got {width}x{height}")
        if not self.path.parent.is_dir():
            raise ValueError(f"folder {str(self.path.parent)!r} for the video does not exist")
        self.camera = camera
        self.width = width
        self.height = height
        self.fps = float(fps)
        self.stride = stride
        self._owns_backend = backend is None
        if backend is None:
            from mppidock.sim.pybullet_backend import PyBulletBackend

            if world is None:
                raise ValueError("VideoRecorder needs a world or a backend")
            backend = PyBulletBackend(world, vessel, lidar)
        self.backend = backend
        self.frame_count = 0
        self._calls = 0
        self._closed = False
        self._gif_frames: list = []
        self._palette = None
        self._tmp: str | None = None
        self._mp4 = None

    @classmethod
    def from_backend(cls, backend, path, camera: str = "chase", width: int = 480,
                     height: int = 360, fps: float = 10.0, stride: int = 1) -> VideoRecorder:
        """A recorder that renders with ``backend``'s PyBullet client (and does not close it)."""
        return cls(backend.world, path, camera, width, height, fps, backend=backend,
                   stride=stride)

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        """``(height, width, 3)`` of a written frame (``2 * width`` for ``"both"``)."""
        w = 2 * self.width if self.camera == "both" else self.width
        return (self.height, w, 3)

    def add_frame(self, state, t: float | None = None) -> None:
        """Render the scene with the hull at ``state`` ``(6,)`` and append the frame.

        ``t`` [s], when given, is stamped in the top-left corner (``t = 12.3 s``).
        """
        if self._closed:
            raise RuntimeError("this VideoRecorder is closed")
        self._calls += 1
        if (self._calls - 1) % self.stride:
            return
        frame = render_frame(self.backend, state, self.camera, self.width, self.height)
        if t is not None:
            frame = _stamp(frame, f"t = {float(t):.1f} s")
        if self.suffix == ".gif":
            self._add_gif(frame)
        else:
            self._add_mp4(frame)
        self.frame_count += 1

    def _add_gif(self, frame: np.ndarray) -> None:
        from PIL import Image

        img = Image.fromarray(frame, mode="RGB")
        if self._palette is None:
            # One palette for the whole clip (taken from the first frame): stable colours.
            self._palette = img.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
            self._gif_frames.append(self._palette)
        else:
            self._gif_frames.append(img.quantize(palette=self._palette,
                                                 dither=Image.Dither.NONE))

    def _new_tmp(self) -> str:
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.suffix,
                                   dir=self.path.parent)
        os.close(fd)
        self._tmp = tmp
        return tmp

    def _add_mp4(self, frame: np.ndarray) -> None:
        if self._mp4 is None:
            h, w, _ = frame.shape
            self._mp4 = self._ffmpeg.write_frames(
                self._new_tmp(), (w, h), fps=self.fps, codec="libx264", pix_fmt_out="yuv420p",
                macro_block_size=1, quality=7,
            )
            self._mp4.send(None)
        self._mp4.send(np.ascontiguousarray(frame))

    def close(self) -> Path | None:
        """Write the file (atomically) and release the backend if the recorder built it.

        Returns the path written, or ``None`` when no frame was recorded (nothing is written).
        Calling it again does nothing.
        """
        if self._closed:
            return self.path if self.frame_count else None
        self._closed = True
        try:
            if self.frame_count == 0:
                return None
            if self.suffix == ".gif":
                tmp = self._new_tmp()
                first, rest = self._gif_frames[0], self._gif_frames[1:]
                first.save(tmp, format="GIF", save_all=True, append_images=rest,
                           duration=max(10, int(round(1000.0 / self.fps))), loop=0,
                           optimize=False, disposal=1)
                self._gif_frames = []
            else:
                self._mp4.close()
                self._mp4 = None
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp made it 0600
            os.replace(self._tmp, self.path)
            self._tmp = None
            return self.path
        finally:
            if self._mp4 is not None:
                try:
                    self._mp4.close()
                except Exception:  # noqa: BLE001 - already failing
                    pass
            if self._tmp is not None and os.path.exists(self._tmp):
                os.unlink(self._tmp)
            if self._owns_backend:
                self.backend.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
