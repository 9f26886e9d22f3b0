"""RGB video of a rollout: the Allegro hand and the object as they are in the simulation.

:class:`RolloutRecorder` renders one world of an in-hand env (``RotationEnv`` / ``ReorientEnv``)
with MuJoCo's OpenGL renderer. It keeps one classic ``MjModel`` of the scene with that world's
object variant written in (``Scene.use_variant``), copies the world's ``qpos`` into an
``MjData`` for every frame, and draws the overlays into the MuJoCo scene (the goal and the
estimated pose as translucent copies of the object or as axes, the commanded axis as an arrow)
and onto the image (a text line, the depth inset). :func:`write_video` writes MP4 (with the
``video`` extra: ``pip install 'dexhier[video]'``) or GIF, :func:`record_rollout` runs a policy
and writes its video, :func:`write_contact_sheet` tiles a few frames of each of several videos
into one still (for pages that cannot play a video), and :func:`frames_to_video_tensor` hands
frames to a TorchRL logger.

OpenGL is imported only when a recorder is made (:func:`select_gl_backend` picks the backend),
so ``dexhier.envs`` and this module import on machines without it.

Example:
    >>> import numpy as np
    >>> cfg = VideoConfig(width=96, height=72)
    >>> cfg.overlays, cfg.fps is None  # fps None: the env's control rate
    (('goal', 'estimate', 'axis', 'text'), True)
    >>> frames = [np.zeros((72, 96, 3), dtype=np.uint8)] * 5
    >>> tuple(frames_to_video_tensor(frames).shape)
    (1, 5, 3, 72, 96)
    >>> from dexhier.envs import RotationConfig, RotationEnv  # doctest: +SKIP
    >>> env = RotationEnv(RotationConfig(num_worlds=4))  # doctest: +SKIP
    >>> record_rollout(env, env.rand_action, steps=40, path="rollout.mp4")  # doctest: +SKIP
    PosixPath('rollout.mp4')
"""

from __future__ import annotations

import copy
import functools
import importlib
import os
import subprocess
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import torch
from tensordict import TensorDictBase

from dexhier import keys
from dexhier.axes import PLAN_AXIS_NAMES, STOP_INDEX, axis_vectors
from dexhier.envs.config import HAND_CENTRE
from dexhier.rotations import quat_distance

OVERLAYS = ("goal", "estimate", "axis", "text")
POSE_STYLES = ("ghost", "axes")
# MUJOCO_GL values this module renders with, and the module of MuJoCo's context for each.
GL_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw", "glx": "mujoco.glfw"}
GL_ORDER = ("egl", "osmesa")  # tried in this order when MUJOCO_GL is unset
GL_HINT = ("install libegl1 and libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa), or set MUJOCO_GL "
           "to a backend that works on this machine")
HIDDEN_GROUP = 5  # geom group of the parked object geoms (MuJoCo draws groups 0-2 by default)


@dataclass(frozen=True)
class ViewConfig:
    """A fixed free camera (MuJoCo's ``mjCAMERA_FREE``), aimed at a point.

    The default frames the palm-up hand from the side of the thumb and slightly above, so the
    four fingers and an object held in them are in view.
    """

    lookat: tuple[float, float, float] = (HAND_CENTRE[0] + 0.03, HAND_CENTRE[1] - 0.01, HAND_CENTRE[2] - 0.01)
    """The point the camera looks at (world frame, m): the middle of hand and object, a few
    cm from the hand centre towards the wrist and the palm."""
    distance: float = 0.40
    """Distance from the camera to ``lookat`` (m)."""
    azimuth: float = 150.0
    """Direction of view about the world z axis (deg; 0 looks along +x)."""
    elevation: float = -35.0
    """Angle of the view above the horizontal (deg; negative looks down)."""

    def __post_init__(self) -> None:
        if self.distance <= 0:
            raise ValueError(f"ViewConfig.distance must be > 0 (m), got {self.distance}")
        if not -90.0 < self.elevation < 90.0:
            raise ValueError(f"ViewConfig.elevation must be in (-90, 90) deg, got {self.elevation}")


@dataclass(frozen=True)
class VideoConfig:
    """What a rollout video shows and how it is written.

    Example:
        >>> VideoConfig(width=96, height=72, second_view=ViewConfig(azimuth=225.0)).views
        2
    """

    width: int = 480
    """Width of one view (pixels, even: H.264 needs even sizes); views sit side by side."""
    height: int = 360
    """Height of a frame (pixels, even)."""
    view: ViewConfig = field(default_factory=ViewConfig)
    """The main camera."""
    second_view: ViewConfig | None = None
    """An optional second camera, drawn to the right of the first."""
    overlays: tuple[str, ...] = OVERLAYS
    """Overlays drawn, among ``OVERLAYS``: the goal pose, the estimated pose, the commanded
    axis (an arrow through the object, STOP written when the planner stops), the text line."""
    pose_style: str = "ghost"
    """How the goal and estimated poses are drawn: "ghost" (a translucent copy of the object)
    or "axes" (the pose's frame axes, x red, y green, z blue, next to the object's own)."""
    ghost_alpha: float = 0.3
    """Opacity of the ghosts and of the goal and estimate axes."""
    object_rgba: tuple[float, float, float, float] = (1.0, 0.55, 0.05, 1.0)
    """Colour of the object (orange, against the hand's greys)."""
    goal_rgba: tuple[float, float, float] = (0.1, 0.9, 0.2)
    """Colour of the goal pose (its ghost, or the caps of its axes)."""
    estimate_rgba: tuple[float, float, float] = (0.2, 0.45, 1.0)
    """Colour of the estimated pose (its ghost, or the caps of its axes)."""
    axis_rgba: tuple[float, float, float, float] = (0.95, 0.1, 0.85, 1.0)
    """Colour of the commanded-axis arrow."""
    backdrop_rgba: tuple[float, float, float, float] | None = (0.55, 0.6, 0.68, 1.0)
    """Colour of a floor drawn under the hand (a decoration, not in the simulation) so the dark
    hand stands out; None: a black background."""
    backdrop_height: float = 0.45
    """World height of that floor (m), below the hand."""
    axis_length: float = 0.04
    """How far the pose axes and the commanded-axis arrow reach beyond the object's bounding
    sphere (m)."""
    fps: float | None = None
    """Frames per second of the written video; None: the env's control rate (20 Hz)."""
    depth_inset: bool = False
    """Show the env's depth image (the student's input) in the lower right corner; the env
    must be built with ``depth=True``."""
    inset_fraction: float = 0.3
    """Height of the depth inset as a fraction of the frame height."""
    depth_range: tuple[float, float] = (0.22, 0.36)
    """Depths (m) mapped onto the inset's colour map, near bright and far dark."""
    depth_cmap: str = "viridis"
    """Matplotlib colour map of the depth inset (background pixels stay black)."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if v < 16 or v % 2:
                raise ValueError(f"VideoConfig.{name} must be an even number >= 16 (H.264 needs even sizes), got {v}")
        unknown = [o for o in self.overlays if o not in OVERLAYS]
        if unknown or len(set(self.overlays)) != len(self.overlays):
            raise ValueError(f"VideoConfig.overlays: unknown or repeated {unknown or list(self.overlays)}; "
                             f"choose among {OVERLAYS}")
        if self.pose_style not in POSE_STYLES:
            raise ValueError(f"VideoConfig.pose_style must be one of {POSE_STYLES}, got {self.pose_style!r}")
        if not 0.0 < self.ghost_alpha < 1.0:
            raise ValueError(f"VideoConfig.ghost_alpha must be in (0, 1), got {self.ghost_alpha}")
        if self.axis_length <= 0:
            raise ValueError(f"VideoConfig.axis_length must be > 0 (m), got {self.axis_length}")
        if self.fps is not None and self.fps <= 0:
            raise ValueError(f"VideoConfig.fps must be > 0, or None for the env's control rate; got {self.fps}")
        if not 0.0 < self.inset_fraction <= 1.0:
            raise ValueError(f"VideoConfig.inset_fraction must be in (0, 1], got {self.inset_fraction}")
        lo, hi = self.depth_range
        if not 0.0 <= lo < hi:
            raise ValueError(f"VideoConfig.depth_range must be (near, far) with 0 <= near < far (m), "
                             f"got {self.depth_range}")

    @property
    def views(self) -> int:
        return 1 if self.second_view is None else 2


# -- the OpenGL backend -----------------------------------------------------------------------------
def _probe(backend: str) -> str | None:
    """None when an OpenGL context of ``backend`` can be made on this machine, else why not.

    Tried in a child process: PyOpenGL binds one platform per process, so a failed EGL try
    here would rule out OSMesa in this process as well.
    """
    code = f"from {GL_MODULES[backend]} import GLContext; c = GLContext(16, 16); c.make_current(); c.free()"
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = backend
    try:
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as err:
        return str(err)
    if run.returncode == 0:
        return None
    lines = run.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit status {run.returncode}"


@functools.cache
def select_gl_backend() -> str:
    """The OpenGL backend MuJoCo's renderer uses here: ``MUJOCO_GL`` when the user set it,
    else the first of ``GL_ORDER`` (EGL, then OSMesa) that can make a context, which is then
    written to ``MUJOCO_GL`` for what starts later (child processes included).

    Raises:
        RuntimeError: no backend works, naming the system packages to install.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        if requested not in GL_MODULES:
            raise RuntimeError(f"MUJOCO_GL={requested!r} cannot render offscreen video; set it to one of "
                               f"{tuple(GL_MODULES)} or unset it to choose automatically")
        return requested
    failures = {}
    for backend in GL_ORDER:
        why = _probe(backend)
        if why is None:
            os.environ["MUJOCO_GL"] = backend
            return backend
        failures[backend] = why
    tried = "; ".join(f"{b}: {why}" for b, why in failures.items())
    raise RuntimeError(f"no OpenGL backend for MuJoCo's renderer ({tried}): {GL_HINT}")


def _make_renderer(model: mujoco.MjModel, *, width: int, height: int):
    """A ``mujoco.Renderer`` on the backend of :func:`select_gl_backend`.

    ``mujoco`` reads ``MUJOCO_GL`` once, when it is first imported (the package imports it
    early), and ``Renderer`` makes its context from ``mujoco.rendering.classic.gl_context``'s
    ``GLContext``: that name is pointed at the chosen backend's class while this renderer is
    made, and put back afterwards.
    """
    backend = select_gl_backend()
    try:
        context = importlib.import_module(GL_MODULES[backend]).GLContext
        from mujoco.rendering.classic import gl_context
        from mujoco.rendering.classic.renderer import Renderer
    except Exception as err:  # ImportError, or the OSError/AttributeError of a missing library
        raise RuntimeError(f"MuJoCo's {backend!r} OpenGL backend (MUJOCO_GL) does not load: {err}; {GL_HINT}") from err
    saved = gl_context.GLContext
    gl_context.GLContext = context
    try:
        return Renderer(model, height=height, width=width)
    except Exception as err:
        raise RuntimeError(f"MuJoCo's renderer could not start on {backend!r} (MUJOCO_GL): {err}; {GL_HINT}") from err
    finally:
        gl_context.GLContext = saved


# -- the recorder -------------------------------------------------------------------------------------
@dataclass
class _Overlay:
    """What one frame draws besides the state: poses (position, wxyz quaternion) and the axis."""

    goal: np.ndarray | None = None
    estimate: tuple[np.ndarray, np.ndarray] | None = None
    axis: np.ndarray | None = None
    axis_name: str | None = None


class RolloutRecorder:
    """Renders one world of an in-hand env as RGB frames, with overlays.

    Args:
        env: a ``RotationEnv`` / ``ReorientEnv``, or a ``TransformedEnv`` over one (its
            ``base_env`` is rendered).
        world: index of the world to render.
        config: what to draw (:class:`VideoConfig`).

    A frame shows the env's current state: the world's ``qpos`` read from the simulation and,
    with the depth inset, the depth the env (or the given TensorDict) holds. The overlays read
    the TensorDict given to :meth:`render` (the env's batch ``[N]``): ``goal_quat`` (drawn at
    the object's position), ``("estimate", "object_pos"/"object_quat")`` or the ``estimate``
    argument, and the commanded axis, ``("plan", "axis")`` (STOP included) or else
    ``rot_axis``. Axes are in the world frame, as the envs' rewards use them. The recorder
    holds an OpenGL context: close it (or use it as a context manager) when done.

    Example:
        >>> from dexhier.envs import RotationConfig, RotationEnv  # doctest: +SKIP
        >>> env = RotationEnv(RotationConfig(num_worlds=4))  # doctest: +SKIP
        >>> with RolloutRecorder(env, world=2, config=VideoConfig(width=96, height=72)) as rec:  # doctest: +SKIP
        ...     td = env.reset()
        ...     for _ in range(5):
        ...         td = env.rand_action(td)
        ...         frame = rec.record(td)  # [72, 96, 3] uint8
        ...         td = env.step(td)["next"]
        ...     rec.write("rollout.mp4")
        PosixPath('rollout.mp4')
    """

    def __init__(self, env, *, world: int = 0, config: VideoConfig | None = None) -> None:
        from dexhier.envs.base import InHandEnv

        cfg = config or VideoConfig()
        base = getattr(env, "base_env", env)
        if not isinstance(base, InHandEnv):
            raise TypeError(f"RolloutRecorder renders an in-hand env (RotationEnv, ReorientEnv or a TransformedEnv "
                            f"over one), got {type(env).__name__}")
        n = base.batch_size[0]
        if not 0 <= world < n:
            raise IndexError(f"world {world} is out of range: the env has {n} worlds (0..{n - 1})")
        if cfg.depth_inset and base.camera is None:
            raise ValueError("VideoConfig.depth_inset=True needs the env's depth image: build the env with "
                             "depth=True, or set depth_inset=False")
        self.env, self.world, self.config = base, world, cfg
        scene = base.scene
        model = scene.use_variant(int(base.sim.variant_ids[world]), copy.copy(scene.mjm))
        self._live_all = _live_geoms(scene, int(base.sim.variant_ids[world]))
        self._live = self._live_all[0]
        model.geom_rgba[self._live_all] = cfg.object_rgba
        for g in getattr(scene, "object_geoms", ()):
            if g not in self._live_all:
                model.geom_group[g] = HIDDEN_GROUP
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, cfg.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, cfg.height)
        model.vis.headlight.ambient = (0.35, 0.35, 0.35)
        model.vis.headlight.diffuse = (0.65, 0.65, 0.65)
        self._model, self._data = model, mujoco.MjData(model)
        self._qpos = slice(scene.object_qpos, scene.object_qpos + 7)
        self._cameras = [_free_camera(v) for v in (cfg.view, cfg.second_view) if v is not None]
        self._renderer = _make_renderer(model, width=cfg.width, height=cfg.height)
        self.frames: list[np.ndarray] = []

    @property
    def fps(self) -> float:
        """Frames per second of the written video: ``config.fps`` or the env's control rate."""
        return self.config.fps if self.config.fps is not None else 1.0 / self.env.control_dt

    # -- frames ---------------------------------------------------------------------------------------
    def render(self, tensordict: TensorDictBase | None = None, *, step: int | None = None,
               estimate: tuple[torch.Tensor, torch.Tensor] | None = None) -> np.ndarray:
        """The current frame, ``[height, width * views, 3]`` uint8.

        Args:
            tensordict: the env's data for this step (batch ``[N]``), read by the overlays.
            step: the step number of the text line (none shown when None).
            estimate: (position ``[3]``, quaternion wxyz ``[4]``) of this world, or of every
                world (``[N, 3]``, ``[N, 4]``): the estimated pose, instead of the
                TensorDict's ``("estimate", ...)`` entries.
        """
        overlay = self._overlay(tensordict, estimate)
        self._data.qpos[:] = self.env.sim.data.qpos[self.world].detach().cpu().double().numpy()
        mujoco.mj_forward(self._model, self._data)
        views = []
        for camera in self._cameras:
            self._renderer.update_scene(self._data, camera=camera)
            self._draw_scene_overlays(overlay)
            views.append(self._renderer.render())
        frame = np.concatenate(views, axis=1)
        if self.config.depth_inset:
            self._draw_depth_inset(frame, tensordict)
        if "text" in self.config.overlays or overlay.axis_name == "STOP":
            frame = self._draw_text(frame, overlay, step)
        return frame

    def record(self, tensordict: TensorDictBase | None = None, *,
               estimate: tuple[torch.Tensor, torch.Tensor] | None = None) -> np.ndarray:
        """Renders the current frame (step = frames recorded so far), keeps it in ``frames``
        and returns it."""
        frame = self.render(tensordict, step=len(self.frames), estimate=estimate)
        self.frames.append(frame)
        return frame

    def write(self, path: str | os.PathLike) -> Path:
        """Writes the recorded frames to ``path`` at :attr:`fps` (:func:`write_video`)."""
        return write_video(self.frames, path, fps=self.fps)

    def project(self, points, *, view: int = 0) -> np.ndarray:
        """Pixel coordinates ``[..., 2]`` (x right, y down, in the frame of :meth:`render`) of
        world points ``[..., 3]`` as camera ``view`` sees them (the cameras are fixed)."""
        if not 0 <= view < len(self._cameras):
            raise IndexError(f"view {view} is out of range: this recorder has {len(self._cameras)} views")
        self._renderer.update_scene(self._data, camera=self._cameras[view])
        cam = mujoco.mjv_averageCamera(*self._renderer.scene.camera)  # the eye a mono image is drawn from
        fwd, up, origin = (np.asarray(x, dtype=np.float64) for x in (cam.forward, cam.up, cam.pos))
        right = np.cross(fwd, up)
        rel = np.asarray(points, dtype=np.float64) - origin
        depth = rel @ fwd
        x, y = cam.frustum_near * (rel @ right) / depth, cam.frustum_near * (rel @ up) / depth
        w, h = self.config.width, self.config.height
        half = 0.5 * (cam.frustum_top - cam.frustum_bottom) * w / h
        u = (x - (cam.frustum_center - half)) / (2 * half) * w + view * w
        v = (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * h
        return np.stack([u, v], axis=-1)

    def close(self) -> None:
        """Frees the OpenGL context."""
        self._renderer.close()

    def __enter__(self) -> RolloutRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- what the overlays read ---------------------------------------------------------------------
    def _overlay(self, td: TensorDictBase | None, estimate) -> _Overlay:
        on = self.config.overlays
        out = _Overlay()
        if td is not None and td.batch_size[:1] != self.env.batch_size:
            raise ValueError(f"render() takes the env's data of one step, batch {tuple(self.env.batch_size)}; "
                             f"got batch {tuple(td.batch_size)}")
        present = set(td.keys(True)) if td is not None else set()
        if "goal" in on and keys.GOAL_QUAT in present:
            out.goal = self._row(td.get(keys.GOAL_QUAT), 4, "goal_quat")
        if "estimate" in on:
            if estimate is not None:
                out.estimate = (self._row(estimate[0], 3, "estimate position"),
                                self._row(estimate[1], 4, "estimate quaternion"))
            elif keys.ESTIMATE_POS in present and keys.ESTIMATE_QUAT in present:
                out.estimate = (self._row(td.get(keys.ESTIMATE_POS), 3, str(keys.ESTIMATE_POS)),
                                self._row(td.get(keys.ESTIMATE_QUAT), 4, str(keys.ESTIMATE_QUAT)))
        if "axis" in on or "text" in on:
            if keys.PLAN_AXIS in present:
                index = int(td.get(keys.PLAN_AXIS)[self.world])
                if not 0 <= index < len(PLAN_AXIS_NAMES):
                    raise ValueError(f"('plan', 'axis') = {index} is not a planner axis "
                                     f"(0..{len(PLAN_AXIS_NAMES) - 1}: {', '.join(PLAN_AXIS_NAMES)})")
                out.axis_name = PLAN_AXIS_NAMES[index]
                out.axis = None if index == STOP_INDEX else axis_vectors(dtype=torch.float64)[index].numpy()
            elif keys.ROT_AXIS in present:
                out.axis = self._row(td.get(keys.ROT_AXIS), 3, "rot_axis")
                out.axis_name = _axis_name(out.axis)
        return out

    def _row(self, value, width: int, name: str) -> np.ndarray:
        """This world's row of ``value`` (``[width]`` or ``[N, width]``) as float64 numpy."""
        if isinstance(value, torch.Tensor):
            value = value.detach().cpu().double()
        a, n = np.asarray(value, dtype=np.float64), self.env.batch_size[0]
        if a.shape == (n, width):
            return a[self.world]
        if a.shape == (width,):
            return a
        raise ValueError(f"{name} must have shape [{width}] (this world) or [{n}, {width}] (every world), "
                         f"got {list(a.shape)}")

    # -- drawing --------------------------------------------------------------------------------------
    def _draw_scene_overlays(self, overlay: _Overlay) -> None:
        cfg, scene = self.config, self._renderer.scene
        pos, quat = self._data.qpos[self._qpos][:3].copy(), self._data.qpos[self._qpos][3:].copy()
        if cfg.backdrop_rgba is not None:
            centre = (*HAND_CENTRE[:2], cfg.backdrop_height)
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX, (2.0, 2.0, 0.001), centre, np.eye(3).ravel(), cfg.backdrop_rgba)
        reach = self._object_reach() + cfg.axis_length  # out of the object
        poses = [(pos, overlay.goal, cfg.goal_rgba)] if overlay.goal is not None else []
        if overlay.estimate is not None:
            poses.append((*overlay.estimate, cfg.estimate_rgba))
        if cfg.pose_style == "ghost":
            sources = {scene.geoms[i].objid: scene.geoms[i] for i in range(scene.ngeom)
                       if scene.geoms[i].objtype == mujoco.mjtObj.mjOBJ_GEOM and scene.geoms[i].objid in self._live_all}
            for p, q, rgb in poses:
                for g in self._live_all:
                    self._add_ghost(sources[g], g, p, q, (*rgb, cfg.ghost_alpha))
        elif poses:
            _add_axes(scene, pos, quat, reach, alpha=1.0, cap=None)
            for p, q, rgb in poses:
                _add_axes(scene, p, q, reach, alpha=cfg.ghost_alpha, cap=rgb)
        if "axis" in cfg.overlays and overlay.axis is not None:
            half = reach * overlay.axis / max(np.linalg.norm(overlay.axis), 1e-9)
            geom = _add_geom(scene, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), pos, np.eye(3).ravel(), cfg.axis_rgba)
            # MuJoCo's renderer draws an arrow over half the length mjv_connector gives it (the
            # tests check that the head reaches pos + half): ask for twice the length
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.15 * cfg.axis_length, pos - half, pos + 3 * half)

    def _object_reach(self) -> float:
        """How far the object's shown geoms reach from its body origin (a single geom: its
        bounding radius)."""
        m, live = self._model, self._live_all
        if len(live) == 1:
            return float(m.geom_rbound[live[0]])
        return float(max(np.linalg.norm(m.geom_pos[g]) + m.geom_rbound[g] for g in live))

    def _add_ghost(self, source, g: int, pos: np.ndarray, quat: np.ndarray, rgba) -> None:
        """A copy of the object's geom ``g`` (drawn as ``source``) for the body pose ``(pos, quat)``."""
        body_quat = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
        geom_pos, geom_quat, mat = np.zeros(3), np.zeros(4), np.zeros(9)
        mujoco.mju_rotVecQuat(geom_pos, self._model.geom_pos[g], body_quat)
        mujoco.mju_mulQuat(geom_quat, body_quat, self._model.geom_quat[g])
        mujoco.mju_quat2Mat(mat, geom_quat)
        ghost = _add_geom(self._renderer.scene, source.type, np.asarray(source.size, dtype=np.float64),
                          pos + geom_pos, mat, rgba)
        ghost.dataid = source.dataid

    def _draw_depth_inset(self, frame: np.ndarray, td: TensorDictBase | None) -> None:
        """The depth image, colour-mapped, in the lower right corner of the first view."""
        import matplotlib
        from PIL import Image

        cfg = self.config
        depth = td.get(keys.DEPTH) if td is not None and keys.DEPTH in td.keys() else self.env.camera.depth
        d = depth[self.world].detach().cpu().numpy().reshape(depth.shape[-2:])
        lo, hi = cfg.depth_range
        rgb = matplotlib.colormaps[cfg.depth_cmap](np.clip((hi - d) / (hi - lo), 0.0, 1.0))[..., :3]
        rgb = (255 * rgb).astype(np.uint8)
        rgb[d <= 0] = 0
        h = max(8, round(cfg.inset_fraction * cfg.height))
        w = max(8, round(h * d.shape[1] / d.shape[0]))
        inset = np.asarray(Image.fromarray(rgb).resize((w, h), Image.NEAREST))
        y0, x0 = cfg.height - h - 2, cfg.width - w - 2
        frame[y0 - 1:y0 + h + 1, x0 - 1:x0 + w + 1] = 255  # a white border
        frame[y0:y0 + h, x0:x0 + w] = inset

    def _draw_text(self, frame: np.ndarray, overlay: _Overlay, step: int | None) -> np.ndarray:
        """The text line at the top left and, when the planner stops, STOP at the top right."""
        from PIL import Image, ImageDraw, ImageFont

        cfg = self.config
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        size = max(9, round(cfg.height / 22))
        if "text" in cfg.overlays:
            words = [] if step is None else [f"step {step}"]
            _, quat = self._data.qpos[self._qpos][:3], self._data.qpos[self._qpos][3:]
            if overlay.goal is not None:
                words.append(f"goal {_distance(quat, overlay.goal):.2f} rad")
            if overlay.estimate is not None:
                words.append(f"est. err {_distance(quat, overlay.estimate[1]):.2f} rad")
            if overlay.axis_name is not None:
                words.append(f"axis {overlay.axis_name}")
            if words:
                draw.text((4, 3), "   ".join(words), fill=(255, 255, 255), font=ImageFont.load_default(size=size),
                          stroke_width=max(1, size // 8), stroke_fill=(0, 0, 0))
        if "axis" in cfg.overlays and overlay.axis_name == "STOP":
            font = ImageFont.load_default(size=2 * size)
            width = draw.textlength("STOP", font=font)
            draw.text((cfg.width - width - 4, 3 + size), "STOP", fill=(255, 40, 40), font=font,
                      stroke_width=max(1, size // 6), stroke_fill=(0, 0, 0))
        return np.asarray(image)


def _live_geoms(scene, variant: int) -> list[int]:
    """The object geoms variant ``variant`` collides with, which the video shows (several for
    a convex decomposition: the video draws its collision parts; a scene of one object geom:
    that one)."""
    if hasattr(scene, "variant_live"):
        return [int(g) for g in scene.object_geoms[scene.variant_live[variant]]]
    if hasattr(scene, "variant_geoms"):
        return [int(scene.variant_geoms[variant])]
    return [int(scene.object_geom)]


def _free_camera(view: ViewConfig) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat
    cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
    return cam


def _add_geom(scene: mujoco.MjvScene, geom_type, size, pos, mat, rgba) -> mujoco.MjvGeom:
    """Appends a decoration geom to ``scene`` (``rgba`` alpha < 1: drawn translucent)."""
    if scene.ngeom >= scene.maxgeom:
        raise RuntimeError(f"the MuJoCo scene is full ({scene.maxgeom} geoms); no room for the overlays")
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, int(geom_type), np.asarray(size, dtype=np.float64), np.asarray(pos, dtype=np.float64),
                        np.asarray(mat, dtype=np.float64), np.asarray(rgba, dtype=np.float32))
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.transparent = rgba[3] < 1.0
    scene.ngeom += 1
    return geom


def _add_axes(scene, pos, quat, length: float, *, alpha: float, cap) -> None:
    """The frame axes of the pose ``(pos, quat)`` (x red, y green, z blue) and, with ``cap``
    (an RGB colour), a ball of that colour at each tip."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat))
    rot = mat.reshape(3, 3)
    for i in range(3):
        tip = pos + length * rot[:, i]
        colour = np.zeros(4)
        colour[i], colour[3] = 1.0, alpha
        geom = _add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), pos, np.eye(3).ravel(), colour)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.04 * length, pos, tip)
        if cap is not None:
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, 0.08 * length), tip, np.eye(3).ravel(),
                      (*cap, alpha))


def _distance(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(quat_distance(torch.as_tensor(q1, dtype=torch.float64), torch.as_tensor(q2, dtype=torch.float64)))


def _axis_name(axis: np.ndarray) -> str:
    """"+x" … "-z" for a canonical axis, else its components."""
    for name, vec in zip(PLAN_AXIS_NAMES, axis_vectors(dtype=torch.float64).numpy(), strict=False):
        if name != "STOP" and np.allclose(axis, vec, atol=1e-4):
            return name
    return "(" + ", ".join(f"{c:.2f}" for c in axis) + ")"


# -- writing --------------------------------------------------------------------------------------------
def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike, *, fps: float) -> Path:
    """Writes RGB frames (``[H, W, 3]`` uint8 each) to ``path`` and returns the path written.

    ``.mp4``: H.264 through imageio's ffmpeg plugin (the ``video`` extra). Without imageio or
    imageio-ffmpeg, a GIF of the same name is written instead, with a warning. ``.gif``: a
    looping GIF through PIL.
    """
    frames = _checked_frames(frames)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"write_video writes .mp4 or .gif files, got {str(path)!r}")
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401  (the plugin imageio's FFMPEG format runs)
        except ImportError as err:
            gif = path.with_suffix(".gif")
            warnings.warn(f"{err.name or 'imageio-ffmpeg'} is not installed, so no MP4: writing {gif} instead "
                          "(pip install 'dexhier[video]')", stacklevel=2)
            path = gif
        else:
            h, w = frames[0].shape[:2]
            if h % 2 or w % 2:
                raise ValueError(f"H.264 needs even frame sizes, got {h}x{w}: crop or pad the frames, or write a .gif")
            imageio.mimwrite(path, frames, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1,
                             ffmpeg_log_level="error")
            return path
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0)
    return path


def write_contact_sheet(videos: Sequence[Sequence[np.ndarray]], path: str | os.PathLike, *, columns: int) -> Path:
    """Writes a PNG with one row per video of ``videos`` (RGB frames ``[H, W, 3]`` uint8, one
    size for all) and ``columns`` frames of it, evenly spaced from its first frame to its last;
    returns the path written.

        >>> import tempfile
        >>> videos = [[np.full((8, 12, 3), i, dtype=np.uint8) for i in range(10)]] * 2
        >>> path = write_contact_sheet(videos, Path(tempfile.mkdtemp()) / "sheet.png", columns=4)
        >>> from PIL import Image
        >>> Image.open(path).size  # (width, height): 4 frames across, 2 rows down
        (48, 16)
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"write_contact_sheet writes a .png file, got {str(path)!r}")
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    if not videos:
        raise ValueError("no videos: record some first")
    checked = [_checked_frames(v) for v in videos]
    if len({v[0].shape for v in checked}) > 1:
        raise ValueError(f"the videos' frames differ in size: {sorted({v[0].shape for v in checked})}")
    rows = [np.concatenate([v[i] for i in np.linspace(0, len(v) - 1, columns).round().astype(int)], axis=1)
            for v in checked]
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(rows, axis=0)).save(path, optimize=True)
    return path


def frames_to_video_tensor(frames: Sequence[np.ndarray]) -> torch.Tensor:
    """Frames (``[H, W, 3]`` uint8 each) as the uint8 ``[1, T, 3, H, W]`` tensor TorchRL's
    loggers' ``log_video`` take (one video of ``T`` frames, as TorchRL's ``VideoRecorder``
    passes them; ``CSVLogger`` needs the leading video dimension, ``WandbLogger`` hands it to
    ``wandb.Video``).

    Meant for a training stage that logs a short video every so many iterations:

        >>> frames = [np.zeros((72, 96, 3), dtype=np.uint8)] * 3
        >>> video = frames_to_video_tensor(frames)  # then: logger.log_video("rollout", video, step=it)
        >>> video.dtype, tuple(video.shape)
        (torch.uint8, (1, 3, 3, 72, 96))

    with the frames from a :class:`RolloutRecorder` on an evaluation env (its ``frames``) and
    ``fps=recorder.fps`` for a ``WandbLogger``.
    """
    video = np.stack(_checked_frames(frames))
    return torch.from_numpy(video).permute(0, 3, 1, 2).unsqueeze(0).contiguous()


def _checked_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("no frames: record some first")
    shape = frames[0].shape
    for f in frames:
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3 or f.shape != shape:
            raise ValueError(f"frames must all be [H, W, 3] uint8 of one size; got {f.dtype} {list(f.shape)} "
                             f"after {list(shape)}")
    return frames


# -- the convenience -------------------------------------------------------------------------------------
@torch.no_grad()
def record_rollout(env, policy: Callable[[TensorDictBase], TensorDictBase], *, steps: int, world: int = 0,
                   path: str | os.PathLike, config: VideoConfig | None = None) -> Path:
    """Resets ``env``, runs ``policy`` deterministically for ``steps`` control steps, renders
    world ``world`` at each step and writes the video to ``path``; returns the path written
    (a ``.gif`` in place of ``.mp4`` without the ``video`` extra, see :func:`write_video`).

    ``policy``: any TensorDict module writing ``"action"`` (``env.rand_action`` for a random
    one). Frame ``t`` shows the state the policy acted on at step ``t``, with its command.
    Worlds that finish an episode are reset as in a rollout (``step_and_maybe_reset``).
    """
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    with RolloutRecorder(env, world=world, config=config) as recorder:
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            td = env.reset()
            for _ in range(steps):
                td = policy(td)
                recorder.record(td)
                _, td = env.step_and_maybe_reset(td)
        return recorder.write(path)
