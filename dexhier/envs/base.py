"""``InHandEnv``: the TorchRL environment shared by the rotation and reorientation tasks.

The env is already batched (``batch_size=[num_worlds]``): one MuJoCo Warp simulation steps
every world. A control step (targets from the action, pushes, 6 physics substeps with metrics,
faults, task reward, observations) and a masked reset (randomization, grasp draw, task reset,
observations) are each one function over preallocated buffers, captured as a CUDA graph on
CUDA and run eagerly on the CPU. ``_step``/``_reset`` only copy TensorDict entries in and out.

Subclasses implement the task: ``_task_specs``, ``_task_reset(mask)``, ``_task_step()`` (writes
``self._reward`` and ``self._success``) and ``_task_obs()`` (extra observation entries).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from dexhier import keys
from dexhier.envs.allegro import JOINT_RANGES, NUM_JOINTS
from dexhier.envs.auto_reset import SyncFreeAutoReset
from dexhier.envs.config import CANONICAL_POSE, HAND_CENTRE, InHandConfig
from dexhier.envs.depth import EnvDepthCamera
from dexhier.envs.grasp_cache import DEFAULT_CACHE, GraspCache, GraspSampler, set_grasp_qpos
from dexhier.envs.grasps import user_object_grasps
from dexhier.envs.metrics import METRIC_NAMES, SubstepMetrics
from dexhier.envs.randomization import DomainRandomizer
from dexhier.envs.scene import build_scene
from dexhier.envs.sim import BatchedSim, SimConfig
from dexhier.rotations import axis_angle_to_quat, quat_multiply
from dexhier.specs import real_box

PRIV_DIM = 9  # object position (3), scale, mass, friction, centre-of-mass offset (3)
# The object scales every registered object draws from: listed sizes 0.9-1.1 times nominal,
# each jittered by up to the default 0.025 (``SceneConfig.scale_jitter``).
PRIV_SCALE_RANGE = (0.875, 1.125)


def priv_ranges(config: InHandConfig, device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(low, high, 1 / (high - low))`` of the privileged physics entries (scale, mass,
    friction, centre of mass x, y, z), each ``[6]``: the ranges the worlds draw them from.

    ``priv_info`` carries these entries mapped to [−1, 1] over their ranges (HORA's
    ``_update_priv_buf``): raw, a ±1 cm centre-of-mass offset would be invisible to the network
    next to a friction of 3. An entry whose range is a single value maps to 0.
    """
    r = config.randomization
    low = torch.tensor([PRIV_SCALE_RANGE[0], r.mass[0], r.friction[0], *(3 * [-r.com_offset])], device=device)
    high = torch.tensor([PRIV_SCALE_RANGE[1], r.mass[1], r.friction[1], *(3 * [r.com_offset])], device=device)
    width = high - low
    inv = torch.where(width > 0, 1.0 / width.clamp_min(1e-12), torch.zeros_like(width))
    return low, high, inv


class InHandEnv(SyncFreeAutoReset, EnvBase):
    """Base class of the in-hand tasks; see ``RotationEnv`` and ``ReorientEnv``.

    Observation keys (batch ``[N]``): ``joint_pos`` (16, noisy measurement), ``joint_target``
    (16, PD targets in force), ``object_pos`` (3), ``object_quat`` (4, wxyz, ground truth),
    ``object_pos_obs`` / ``object_quat_obs`` (noisy), ``priv_info`` (9: the object position in
    metres, then scale, mass, friction and centre-of-mass offset mapped to [−1, 1] over their
    randomization ranges, see :func:`priv_ranges`), ``success`` (1),
    ``("info", name)`` per reward term and metric (1 each), ``("info", "sim_faults")`` and,
    with ``depth=True``, ``depth`` (1×H×W, metres, 0 = background; hand pixels are background).
    Action: ``action`` (16) in [-1, 1]; targets += action * action_scale, clamped to limits.
    """

    _reward_terms: tuple[str, ...] = ()

    def __init__(self, config: InHandConfig) -> None:
        super().__init__(device=torch.device(config.device), batch_size=torch.Size([config.num_worlds]))
        self.config = cfg = config
        self.scene = build_scene(cfg.scene)
        self.sim = BatchedSim(self.scene, SimConfig(
            num_worlds=cfg.num_worlds, device=cfg.device, nconmax=cfg.nconmax, njmax=cfg.njmax,
            use_graph=cfg.use_graph, first_world=cfg.first_world))
        n, dev = cfg.num_worlds, self.device
        self.control_dt = cfg.scene.timestep * self.sim.config.substeps
        self._gen = torch.Generator(device=dev)
        self._gen.manual_seed(cfg.seed)
        self.randomizer = DomainRandomizer(self.sim, cfg.randomization, control_dt=self.control_dt)
        self.metrics = SubstepMetrics(self.sim, control_dt=self.control_dt)
        self.grasps = self._make_grasp_sampler()
        self.joint_lo = torch.as_tensor(JOINT_RANGES[:, 0], dtype=torch.float32, device=dev)
        self.joint_hi = torch.as_tensor(JOINT_RANGES[:, 1], dtype=torch.float32, device=dev)
        scales = torch.as_tensor(self.scene.variant_scales(), dtype=torch.float32, device=dev)
        self.world_scale = scales[self.sim.variant_ids]
        self.hand_centre = torch.tensor(HAND_CENTRE, device=dev)
        self._priv_lo, self._priv_hi, self._priv_inv_width = priv_ranges(cfg, dev)
        # Host-side constants made once: a captured graph cannot copy from host memory.
        canonical = self.sim.qpos0.clone()
        a = self.scene.object_qpos
        canonical[:16] = torch.tensor(CANONICAL_POSE, device=dev)
        canonical[a:a + 3] = self.hand_centre
        canonical[a + 3:a + 7] = torch.tensor([1.0, 0.0, 0.0, 0.0], device=dev)
        self._canonical_qpos = canonical
        # Static buffers the captured graphs read and write (never rebound).
        z = lambda *s, **k: torch.zeros(n, *s, device=dev, **k)  # noqa: E731
        self._action, self._target, self._init_qpos = z(NUM_JOINTS), z(NUM_JOINTS), z(self.scene.mjm.nq)
        self._reset_mask = torch.ones(n, dtype=torch.bool, device=dev)
        self._steps = z(dtype=torch.long)
        self._reward, self._success = z(), z(dtype=torch.bool)
        self._terminated, self._truncated, self._faults = (z(dtype=torch.bool) for _ in range(3))
        self._terms = z(len(self._reward_terms))
        self._obs = {k: z(w) for k, w in ((keys.JOINT_POS, 16), (keys.OBJECT_POS_OBS, 3), (keys.OBJECT_QUAT_OBS, 4))}
        self.fault_count = torch.zeros((), dtype=torch.long, device=dev)
        self.camera = EnvDepthCamera(self.sim, cfg, self._gen) if cfg.depth else None
        self._make_spec()
        self._run_reset = self.sim.capture(self._reset_masked, (self._gen,))
        self._run_step = self.sim.capture(self._control_step, (self._gen,))
        if self.sim.config.graph:  # the warm-ups stepped the worlds: start them clean
            self._reset_mask.fill_(True)
            self._run_reset()

    # -- construction ---------------------------------------------------------------------------
    def _make_grasp_sampler(self) -> GraspSampler | None:
        """Grasps from the cache (``grasp_cache``) for the built-in objects, merged with each
        user object's own (read beside its mesh, or generated there on first use)."""
        path = self.config.grasp_cache
        if path is None:
            return None
        scene_cfg = self.config.scene
        cache = GraspCache({}, {}, {})
        if scene_cfg.objects:
            cache = GraspCache.load(DEFAULT_CACHE if path == "default" else path)
        for spec in scene_cfg.user_objects:
            cache = cache.merged(user_object_grasps(scene_cfg, spec, device=str(self.device)))
        return GraspSampler(cache, self.scene, self.device)

    def _make_spec(self) -> None:
        n = self.batch_size
        vec = lambda w: real_box((*n, w), device=self.device)  # noqa: E731
        info = {k: vec(1) for k in (*self._reward_terms, *METRIC_NAMES)}
        info[keys.SIM_FAULTS[1]] = Unbounded(shape=(*n, 1), dtype=torch.long, device=self.device)
        obs = {
            keys.JOINT_POS: vec(16), keys.JOINT_TARGET: vec(16), keys.OBJECT_POS: vec(3), keys.OBJECT_QUAT: vec(4),
            keys.OBJECT_POS_OBS: vec(3), keys.OBJECT_QUAT_OBS: vec(4), keys.PRIV_INFO: vec(PRIV_DIM),
            keys.SUCCESS: Unbounded(shape=(*n, 1), dtype=torch.bool, device=self.device),
            keys.INFO: Composite(info, shape=n, device=self.device),
        }
        if self.camera is not None:
            cam = self.config.depth_renderer.camera
            obs[keys.DEPTH] = real_box((*n, 1, cam.height, cam.width), device=self.device, low=0.0)
        obs.update(self._task_specs())
        self.observation_spec = Composite(obs, shape=n, device=self.device)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*n, 16), device=self.device)
        self.reward_spec = real_box((*n, 1), device=self.device)
        flag = lambda: Categorical(2, shape=(*n, 1), dtype=torch.bool, device=self.device)  # noqa: E731
        self.done_spec = Composite({keys.DONE: flag(), keys.TERMINATED: flag(), keys.TRUNCATED: flag()}, shape=n,
                                   device=self.device)

    # -- the two captured functions ---------------------------------------------------------------
    def _reset_masked(self) -> None:
        mask = self._reset_mask
        self.randomizer.randomize(mask, self._gen)
        qpos, target = self._initial_state()
        self.sim.reset_worlds(mask, qpos, target)
        mk = mask[:, None]
        self._target.copy_(torch.where(mk, target, self._target))
        self._init_qpos.copy_(torch.where(mk, qpos, self._init_qpos))
        self._steps.masked_fill_(mask, 0)
        for buf in (self._reward, self._success, self._terminated, self._truncated, self._faults):
            buf.masked_fill_(mask, 0)
        self._terms.masked_fill_(mk, 0.0)
        self.metrics.values.masked_fill_(mk, 0.0)
        if self.camera is not None:
            self.camera.reset(mask)
        self._task_reset(mask)
        self._observe(mask)

    def _initial_state(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-world reset qpos ``[N, nq]`` and PD targets ``[N, 16]``."""
        qpos = self._canonical_qpos.expand(self.config.num_worlds, -1).clone()
        if self.grasps is not None:
            set_grasp_qpos(qpos, self.grasps.sample(self.sim.variant_ids, self._gen), self.scene.object_qpos)
        return qpos, qpos[:, :16].clone()

    def _control_step(self) -> None:
        cfg, sim = self.config, self.sim
        self._target.copy_(torch.clamp(self._target + self._action.clamp(-1, 1) * cfg.action_scale,
                                       self.joint_lo, self.joint_hi))
        sim.data.ctrl.copy_(self._target)
        self.randomizer.push(self._gen)
        self.metrics.begin()
        sim.physics_step(self.metrics.accumulate)
        self.metrics.finish()
        self._steps.add_(1)
        faults = sim.faults()
        if cfg.max_object_speed is not None:
            faults |= sim.object_velocity()[0].norm(dim=-1) > cfg.max_object_speed
        self._faults.copy_(faults)
        self.fault_count.add_(faults.sum())
        # Never continue on a broken state: put faulted worlds back to their episode start.
        sim.reset_worlds(faults, self._init_qpos, self._init_qpos[:, :16])
        # the rewind set their PD targets to the start pose: report (and step from) those
        self._target.copy_(torch.where(faults[:, None], self._init_qpos[:, :16], self._target))
        pos, _ = sim.object_pose()
        dropped = pos[:, 2] < cfg.drop_height
        if cfg.drop_depth is not None:
            dropped |= pos[:, 2] < self._init_qpos[:, self.scene.object_qpos + 2] - cfg.drop_depth
        if cfg.drop_radius is not None:
            dropped |= (pos[:, :2] - self.hand_centre[:2]).norm(dim=-1) > cfg.drop_radius
        self._terminated.copy_(dropped & ~faults)
        self._truncated.copy_((self._steps >= cfg.episode_length) | faults)
        self._task_step()  # after the drop check: a task may add terminations of its own
        self._reward.masked_fill_(faults, 0.0)
        self._terms.masked_fill_(faults[:, None], 0.0)
        self.metrics.values.masked_fill_(faults[:, None], 0.0)  # they were computed from NaNs
        self._observe()

    def _observe(self, reset: torch.Tensor | None = None) -> None:
        """Observations of every world; depth only for the ``reset`` worlds where given (the
        others keep the images of their last step, which a reset leaves as they were)."""
        cfg, sim = self.config, self.sim
        q = sim.data.qpos[:, :16]
        noise = 2.0 * torch.rand(q.shape, generator=self._gen, device=self.device) - 1.0
        self._obs[keys.JOINT_POS].copy_(q + cfg.joint_noise * noise)
        pos, quat = sim.object_pose()
        self._obs[keys.OBJECT_POS_OBS].copy_(pos + cfg.object_pos_noise * torch.randn(pos.shape, generator=self._gen, device=self.device))
        rotvec = cfg.object_rot_noise * torch.randn(pos.shape, generator=self._gen, device=self.device)
        self._obs[keys.OBJECT_QUAT_OBS].copy_(quat_multiply(axis_angle_to_quat(rotvec), quat))
        if self.camera is not None:
            # mj_step leaves geom poses from before its last integration, and a reset leaves
            # them at the old state: bring the hand's occluders to the object's instant
            self.sim.kinematics()
            self.camera.render(reset)

    # -- TorchRL interface ----------------------------------------------------------------------------
    def _output(self) -> TensorDict:
        n, sim = self.batch_size, self.sim
        pos, quat = sim.object_pose()
        physics = torch.cat([self.world_scale[:, None], self.randomizer.priv], dim=-1)
        priv = torch.cat([pos, (2.0 * physics - self._priv_hi - self._priv_lo) * self._priv_inv_width], dim=-1)
        info = {k: self._terms[:, i:i + 1] for i, k in enumerate(self._reward_terms)}
        info.update({k: v[:, None] for k, v in self.metrics.as_dict().items()})
        info[keys.SIM_FAULTS[1]] = self._faults[:, None].long()
        out = {
            keys.JOINT_POS: self._obs[keys.JOINT_POS], keys.JOINT_TARGET: self._target, keys.OBJECT_POS: pos,
            keys.OBJECT_QUAT: quat, keys.OBJECT_POS_OBS: self._obs[keys.OBJECT_POS_OBS],
            keys.OBJECT_QUAT_OBS: self._obs[keys.OBJECT_QUAT_OBS], keys.PRIV_INFO: priv,
            keys.SUCCESS: self._success[:, None], keys.INFO: info,
            keys.REWARD: self._reward[:, None],
            keys.TERMINATED: self._terminated[:, None], keys.TRUNCATED: self._truncated[:, None],
            keys.DONE: (self._terminated | self._truncated)[:, None],
        }
        if self.camera is not None:
            out[keys.DEPTH] = self.camera.depth
        out.update(self._task_obs())
        # Clone: the buffers are overwritten by the next step, the collector keeps these.
        return TensorDict(out, batch_size=n, device=self.device).clone()

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        """Reset the worlds of ``"_reset"`` (``[N, 1]`` or ``[N]``; all worlds without it).

        The only other keys read are the task's reset inputs (``_apply_reset_options``, its
        ``state_spec``); everything else in ``tensordict`` (observations carried over from a
        step, say) is not read.
        """
        partial = tensordict is not None and keys.RESET in tensordict.keys()
        if partial:
            self._reset_mask.copy_(tensordict.get(keys.RESET).reshape(self.batch_size))
        else:
            self._reset_mask.fill_(True)
        inputs = self._apply_reset_options(tensordict)
        self._run_reset()
        if self.config.stagger_episodes and not partial:
            # outside the captured reset: its buffers keep their addresses, only the values change
            self._steps.random_(0, self.config.episode_length, generator=self._gen)
        return self._output().exclude(keys.REWARD).update(inputs)

    def _apply_reset_options(self, tensordict: TensorDict | None) -> dict[str, torch.Tensor]:
        """Read the caller's reset inputs from ``tensordict`` into the task's buffers (raising
        on a value the task cannot honour) and return them as the reset reports them.

        A task with reset inputs declares them in ``state_spec`` (set in its ``_make_spec``),
        which is what makes a ``TransformedEnv`` forward them to this env; the reset output
        must then hold every one of them (``check_env_specs``). Default: no inputs.
        """
        return {}

    def _step(self, tensordict: TensorDict) -> TensorDict:
        self._action.copy_(tensordict.get(keys.ACTION))
        self._run_step()
        return self._output()

    def _set_seed(self, seed: int | None) -> None:
        self._gen.manual_seed(int(seed) if seed is not None else 0)

    # -- task hooks -----------------------------------------------------------------------------------
    def _task_specs(self) -> dict:
        return {}

    def _task_reset(self, mask: torch.Tensor) -> None:
        pass

    def _task_step(self) -> None:
        raise NotImplementedError

    def _task_obs(self) -> dict[str, torch.Tensor]:
        return {}

