"""RGB rollout videos (``dexhier.envs.video``): frames of one world, overlays where the poses
are, the error without an OpenGL backend, MP4 / GIF files and TorchRL's video logging.

Tests that render skip, with the message naming the system packages to install, on a machine
without an OpenGL backend; the backend error, writing and logging tests run everywhere.
"""

from __future__ import annotations

import doctest
import math
import sys
import warnings

import mujoco
import numpy as np
import pytest
import torch

from dexhier.envs import video
from dexhier.envs.video import (
    RolloutRecorder,
    VideoConfig,
    frames_to_video_tensor,
    record_rollout,
    write_contact_sheet,
    write_video,
)
from dexhier.rotations import quat_multiply

SMALL = {"width": 96, "height": 72}
CYLINDER = 3  # world 3 holds a cylinder (round-robin variants: 3 tennis balls, then 3 cylinders)


def _renderer_or_skip() -> None:
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
    try:
        video._make_renderer(model, width=16, height=16).close()
    except RuntimeError as err:  # names the system packages to install
        pytest.skip(str(err))


@pytest.fixture(scope="module")
def env():
    _renderer_or_skip()
    from dexhier.envs import RotationConfig, RotationEnv, SceneConfig

    env = RotationEnv(RotationConfig(num_worlds=4, depth=True,
                                     scene=SceneConfig(objects=("tennis_ball", "cylinder_square"))))
    yield env
    env.close()


def _frames(n: int = 5) -> list[np.ndarray]:
    """``n`` different synthetic frames (no OpenGL needed)."""
    frames = []
    for k in range(n):
        f = np.zeros((72, 96, 3), dtype=np.uint8)
        f[10 + 8 * k:20 + 8 * k, 10:40] = (255, 128, 0)
        frames.append(f)
    return frames


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[K, 2]`` (x, y) of the pixels that differ between two frames."""
    ys, xs = np.nonzero(np.abs(a.astype(int) - b.astype(int)).sum(-1) > 24)
    return np.stack([xs, ys], axis=-1)


def _object(env, world: int) -> tuple[np.ndarray, np.ndarray]:
    pos, quat = env.sim.object_pose()
    return pos[world].double().numpy(), quat[world].double().numpy()


def _pixel_radius(rec: RolloutRecorder, centre: np.ndarray, radius: float) -> float:
    """How far (pixels) the sphere of ``radius`` around ``centre`` reaches in the image."""
    c = rec.project(centre)
    offsets = radius * np.concatenate([np.eye(3), -np.eye(3)])
    return float(np.linalg.norm(rec.project(centre + offsets) - c, axis=-1).max())


# -- frames ---------------------------------------------------------------------------------------
def test_frames_of_one_world_follow_its_object(env):
    td = env.reset()
    a = env.scene.object_qpos
    with RolloutRecorder(env, world=2, config=VideoConfig(**SMALL)) as rec:
        frames = []
        for k in range(5):
            if k:
                env.sim.data.qpos[2, a:a + 3] += torch.tensor([0.0, 0.01, 0.005])
            frames.append(rec.record(td))
        other = env.sim.data.qpos[1].clone()
        env.sim.data.qpos[1, a + 2] += 0.05  # another world's object: not in this world's picture
        again = rec.render(td, step=4)
        env.sim.data.qpos[1] = other
    assert len(rec.frames) == 5
    for f in frames:
        assert f.shape == (72, 96, 3) and f.dtype == np.uint8
    for f0, f1 in zip(frames, frames[1:], strict=False):
        assert len(_changed(f0, f1)) > 20
    np.testing.assert_array_equal(again, frames[-1])


def test_two_views_sit_side_by_side(env):
    env.reset()
    cfg = VideoConfig(**SMALL, overlays=(), second_view=video.ViewConfig(azimuth=240.0))
    with RolloutRecorder(env, world=0, config=cfg) as rec:
        frame = rec.render()
        pos, _ = _object(env, 0)
        x1, _ = rec.project(pos, view=1)
    assert frame.shape == (72, 2 * 96, 3)
    assert 96 <= x1 < 2 * 96


# -- overlays ---------------------------------------------------------------------------------------
def test_goal_ghost_and_estimate_appear_where_the_poses_are(env):
    td = env.reset()
    pos, quat = _object(env, CYLINDER)
    turn = torch.tensor([math.cos(0.6), math.sin(0.6), 0.0, 0.0], dtype=torch.float64)
    td["goal_quat"] = quat_multiply(turn, torch.as_tensor(quat))[None].expand(4, 4).float()
    est_pos = pos + np.array([0.0, 0.0, 0.04])
    plain = VideoConfig(**SMALL, overlays=())
    with RolloutRecorder(env, world=CYLINDER, config=plain) as rec:
        base = rec.render(td)
        centre, reach = rec.project(pos), _pixel_radius(rec, pos, rec._model.geom_rbound[rec._live])
        est_centre = rec.project(est_pos)
    with RolloutRecorder(env, world=CYLINDER, config=VideoConfig(**SMALL, overlays=("goal",))) as rec:
        ghost = _changed(base, rec.render(td))
    assert len(ghost) > 10
    assert np.linalg.norm(ghost.mean(0) - centre) < 0.35 * reach
    assert np.linalg.norm(ghost - centre, axis=-1).max() < reach + 2

    td["estimate", "object_pos"] = torch.as_tensor(est_pos, dtype=torch.float32)[None].expand(4, 3)
    td["estimate", "object_quat"] = torch.as_tensor(quat, dtype=torch.float32)[None].expand(4, 4)
    with RolloutRecorder(env, world=CYLINDER, config=VideoConfig(**SMALL, overlays=("estimate",))) as rec:
        from_td = rec.render(td)
        given = rec.render(None, estimate=(torch.as_tensor(est_pos), torch.as_tensor(quat)))
    np.testing.assert_array_equal(from_td, given)
    shown = _changed(base, given)
    assert len(shown) > 10
    assert np.linalg.norm(shown.mean(0) - est_centre) < np.linalg.norm(shown.mean(0) - centre)
    assert np.linalg.norm(shown - est_centre, axis=-1).max() < reach + 2


def test_axis_arrow_reaches_its_head_and_stop_is_written(env):
    td = env.reset()
    td["rot_axis"] = torch.tensor([0.0, 0.0, 1.0]).expand(4, 3).clone()
    pos, _ = _object(env, CYLINDER)
    with RolloutRecorder(env, world=CYLINDER, config=VideoConfig(**SMALL, overlays=())) as rec:
        base = rec.render(td)
    with RolloutRecorder(env, world=CYLINDER, config=VideoConfig(**SMALL, overlays=("axis",))) as rec:
        arrow = _changed(base, rec.render(td))
        head = rec.project(pos + (rec._model.geom_rbound[rec._live] + rec.config.axis_length) * np.array([0, 0, 1.0]))
        td["plan", "axis"] = torch.full((4,), 6)  # STOP: no arrow, the word instead
        stop = _changed(base, rec.render(td))
        td["plan", "axis"] = torch.full((4,), 7)
        with pytest.raises(ValueError, match="planner axis"):
            rec.render(td)
    assert np.linalg.norm(arrow - head, axis=-1).min() < 2.5  # the head is drawn where it should be
    assert arrow[:, 1].min() > head[1] - 3  # and no farther
    assert len(stop) > 10 and stop[:, 0].min() > 96 / 3 and stop[:, 1].max() < 72 / 2  # top right


def test_depth_inset_shows_the_env_depth(env):
    td = env.reset()
    cfg = VideoConfig(**SMALL, overlays=(), depth_inset=True)
    with RolloutRecorder(env, world=0, config=cfg) as rec:
        frame = rec.render(td)
    h = round(cfg.inset_fraction * cfg.height)
    inset = frame[72 - h - 2:72 - 2, 96 - h - 2:96 - 2]  # the depth image is square
    assert (frame[72 - h - 3, 96 - h - 3] == 255).all()  # the border
    seen = (inset.sum(-1) > 0).mean()
    assert seen > 0
    assert abs(seen - float((td["depth"][0] > 0).float().mean())) < 0.05


def test_bad_input_is_refused(env, monkeypatch):
    with pytest.raises(IndexError, match="out of range: the env has 4 worlds"):
        RolloutRecorder(env, world=4, config=VideoConfig(**SMALL))
    with pytest.raises(ValueError, match="overlays"):
        VideoConfig(overlays=("goal", "fingertips"))
    with pytest.raises(ValueError, match="even"):
        VideoConfig(width=95)
    with pytest.raises(TypeError, match="in-hand env"):
        RolloutRecorder(object(), world=0)
    with RolloutRecorder(env, world=0, config=VideoConfig(**SMALL)) as rec:
        with pytest.raises(ValueError, match="batch"):
            rec.render(env.reset()[:2])
        with pytest.raises(ValueError, match="estimate position"):
            rec.render(estimate=(torch.zeros(2), torch.zeros(4)))
    monkeypatch.setattr(env, "camera", None)
    with pytest.raises(ValueError, match="depth=True"):
        RolloutRecorder(env, world=0, config=VideoConfig(**SMALL, depth_inset=True))


# -- the OpenGL backend -------------------------------------------------------------------------------
def test_no_gl_backend_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(video, "_probe", lambda backend: f"lib for {backend} cannot be opened")
    video.select_gl_backend.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="no OpenGL backend") as err:
            video.select_gl_backend()
    finally:
        video.select_gl_backend.cache_clear()
    for needed in ("egl: lib for egl", "osmesa: lib for osmesa", "libegl1", "libosmesa6", "MUJOCO_GL"):
        assert needed in str(err.value)
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(RuntimeError, match="MUJOCO_GL='vulkan'"):
        video.select_gl_backend()


def test_a_backend_that_does_not_load_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setitem(video.GL_MODULES, "egl", "dexhier_no_such_gl_module")
    video.select_gl_backend.cache_clear()
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
    try:
        with pytest.raises(RuntimeError, match="does not load.*libegl1"):
            video._make_renderer(model, width=16, height=16)
    finally:
        video.select_gl_backend.cache_clear()


# -- files and loggers ----------------------------------------------------------------------------------
def test_record_rollout_writes_an_mp4_at_the_control_rate(env, tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    path = record_rollout(env, env.rand_action, steps=5, world=1, path=tmp_path / "rollout.mp4",
                          config=VideoConfig(**SMALL))
    assert path == tmp_path / "rollout.mp4"
    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        assert reader.count_frames() == 5
        assert reader.get_meta_data()["fps"] == pytest.approx(1.0 / env.control_dt)
        assert reader.get_data(0).shape == (72, 96, 3)
    finally:
        reader.close()


def test_gif_when_imageio_ffmpeg_is_missing(tmp_path, monkeypatch):
    from PIL import Image

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # its import now fails
    with pytest.warns(UserWarning, match="imageio_ffmpeg is not installed"):
        path = write_video(_frames(), tmp_path / "rollout.mp4", fps=20.0)
    assert path == tmp_path / "rollout.gif"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a .gif asked for is no fallback: no warning
        asked = write_video(_frames(), tmp_path / "asked.gif", fps=20.0)
    for p in (path, asked):
        with Image.open(p) as gif:
            assert gif.n_frames == 5 and gif.size == (96, 72) and gif.info["duration"] == 50
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        write_video(_frames(), tmp_path / "rollout.avi", fps=20.0)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "rollout.gif", fps=20.0)


def test_contact_sheet_tiles_evenly_spaced_frames_one_row_per_video(tmp_path):
    from PIL import Image

    def video_of(row: int) -> list[np.ndarray]:  # frame k of video `row` is filled with 10 * row + k
        return [np.full((6, 8, 3), 10 * row + k, dtype=np.uint8) for k in range(10)]

    path = write_contact_sheet([video_of(0), video_of(1)], tmp_path / "sheet.png", columns=4)
    sheet = np.asarray(Image.open(path))
    assert sheet.shape == (12, 32, 3)
    tiles = sheet[::6, ::8, 0].tolist()  # one pixel per tile
    assert tiles == [[0, 3, 6, 9], [10, 13, 16, 19]]  # first to last frame of each video
    with pytest.raises(ValueError, match="differ in size"):
        write_contact_sheet([video_of(0), _frames()], tmp_path / "bad.png", columns=2)
    with pytest.raises(ValueError, match="columns must be >= 1"):
        write_contact_sheet([video_of(0)], tmp_path / "bad.png", columns=0)
    with pytest.raises(ValueError, match=".png"):
        write_contact_sheet([video_of(0)], tmp_path / "bad.jpg", columns=2)
    with pytest.raises(ValueError, match="no videos"):
        write_contact_sheet([], tmp_path / "bad.png", columns=2)


def test_csv_logger_takes_the_video_tensor(tmp_path):
    from torchrl.record.loggers.csv import CSVLogger

    frames = _frames()
    video_tensor = frames_to_video_tensor(frames)
    assert video_tensor.dtype == torch.uint8 and video_tensor.shape == (1, 5, 3, 72, 96)
    np.testing.assert_array_equal(video_tensor[0, 2].permute(1, 2, 0).numpy(), frames[2])
    logger = CSVLogger(exp_name="run", log_dir=str(tmp_path))
    logger.log_video("rollout", video_tensor, step=3)
    written = tmp_path / "run" / "videos" / "rollout_3.pt"
    assert written.exists()
    torch.testing.assert_close(torch.load(written), video_tensor)


def test_docstring_examples():
    assert doctest.testmod(video, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0
