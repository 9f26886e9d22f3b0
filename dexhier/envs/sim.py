"""Batched hand + object physics on MuJoCo Warp, with torch views and CUDA-graph capture.

``BatchedSim`` owns one ``mujoco_warp`` model/data pair for ``num_worlds`` worlds, exposes
their state as zero-copy torch views (``sim.data``, ``sim.model``), writes each world's object
variant into the batched model fields, and runs masked resets in torch so that the whole
control step, resets included, can live in one CUDA graph. Faults (any MuJoCo Warp overflow
flag or a non-finite state) are detected by ``faults()``; the caller resets those worlds.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from dexhier.envs.bridge import WarpViews
from dexhier.envs.narrowphase import enable_grouped_candidates
from dexhier.envs.scene import VARIANT_FIELDS, Scene
from dexhier.rotations import quat_rotate

log = logging.getLogger(__name__)

# Capacity overflows and broken collision buffers make the state wrong; solver iteration limits
# only make it less converged (they are common in hard contacts and are not faults).
# Classic MuJoCo's bound on a sane qpos/qvel entry (mjMAXVAL): beyond it, mj_step warns and resets.
MAX_STATE_VALUE = 1e10
FAULT_OVERFLOWS = int(mjw.OverflowType.ALL & ~(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS))

DATA_VIEWS = ("qpos", "qvel", "qacc", "ctrl", "act", "qacc_warmstart", "qfrc_applied",
              "xfrc_applied", "actuator_force", "xpos", "xquat", "site_xpos", "geom_xpos",
              "geom_xmat", "time", "overflow", "nacon")
# Contact and constraint-row capacity per world when SimConfig leaves them out. A convex
# decomposition touches a finger with several parts at once (each part pair with its own
# multi-point contact), and a drop onto the hand then needs about twice the rows of one hull.
NCONMAX, NJMAX = 40, 192
DECOMPOSED_NCONMAX, DECOMPOSED_NJMAX = 96, 384
# Per-world model fields: the variant fields plus what domain randomization writes.
BATCHED_MODEL_FIELDS = tuple(name for name, _ in VARIANT_FIELDS) + (
    "geom_friction", "body_subtreemass", "body_invweight0", "dof_invweight0",
    "actuator_gainprm", "actuator_biasprm",
)


@dataclass(frozen=True)
class SimConfig:
    """Sizes and devices of the batched simulation.

    Args:
        num_worlds: number of parallel worlds.
        device: "cpu" or "cuda[:k]"; Warp and torch share it.
        substeps: physics steps per control step (120 Hz / 20 Hz = 6).
        nconmax: contacts per world, pooled over worlds (MuJoCo Warp's default of 48 total per
            world is not the limit that bites; a hand grasp makes ~10-30). None: ``NCONMAX``,
            or ``DECOMPOSED_NCONMAX`` for a scene with a convex decomposition
            (:func:`default_capacity`).
        njmax: constraint rows per world, a strict per-world cap (contacts x 4 for pyramidal
            cones + joint limits + joint friction). None: ``NJMAX`` or ``DECOMPOSED_NJMAX``.
        use_graph: capture the control step as a CUDA graph (CUDA only; raises on CPU).
        first_world: index of the first world among the worlds of a run that several sims
            share (a data-parallel rank's share of them); it shifts the round-robin of the
            default variants, so that the shares together hold one sim's of all the worlds.
    """

    num_worlds: int = 16
    device: str = "cpu"
    substeps: int = 6
    nconmax: int | None = None
    njmax: int | None = None
    use_graph: bool | None = None
    first_world: int = 0

    def __post_init__(self) -> None:
        if self.num_worlds < 1:
            raise ValueError(f"SimConfig.num_worlds must be >= 1, got {self.num_worlds}")
        if self.first_world < 0:
            raise ValueError(f"SimConfig.first_world must be >= 0, got {self.first_world}")
        if self.substeps < 1:
            raise ValueError(f"SimConfig.substeps must be >= 1, got {self.substeps}")
        if any(v is not None and v < 1 for v in (self.nconmax, self.njmax)):
            raise ValueError("SimConfig.nconmax and njmax must be >= 1 (or None for the scene's default)")
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ValueError(f"SimConfig.device must be 'cpu' or 'cuda[:k]', got {self.device!r}")
        if self.use_graph and self.device == "cpu":
            raise ValueError("SimConfig.use_graph=True needs a CUDA device; CUDA graphs do not exist on the CPU")

    @property
    def graph(self) -> bool:
        return self.device != "cpu" if self.use_graph is None else self.use_graph


def default_capacity(scene: Scene) -> tuple[int, int]:
    """``(nconmax, njmax)`` for ``scene``: more room when a variant collides as a convex
    decomposition (see ``DECOMPOSED_NJMAX``)."""
    if any(v.decomposed for v in scene.variants):
        return DECOMPOSED_NCONMAX, DECOMPOSED_NJMAX
    return NCONMAX, NJMAX


class BatchedSim:
    """``num_worlds`` copies of a scene stepped together on one device.

    Args:
        scene: the compiled scene (``dexhier.envs.scene.build_scene``).
        config: sizes, device, graph capture.
        variant_ids: ``[num_worlds]`` variant of each world; round-robin by default (from
            ``config.first_world`` on), so one batch mixes every (object, scale) variant.

    Attributes:
        nconmax / njmax: the contact and constraint-row capacity in use (the config's, or
            :func:`default_capacity`).
        data: ``WarpViews`` over ``DATA_VIEWS`` (e.g. ``sim.data.qpos``: ``[num_worlds, 23]``).
        model: ``WarpViews`` over ``BATCHED_MODEL_FIELDS`` (``[num_worlds, ...]`` each).
        variant_ids: ``[num_worlds]`` long tensor.

    Example:
        >>> from dexhier.envs.scene import SceneConfig, build_scene
        >>> sim = BatchedSim(build_scene(SceneConfig(objects=("tennis_ball",))), SimConfig(num_worlds=2))
        >>> sim.data.qpos.shape
        torch.Size([2, 23])
    """

    def __init__(self, scene: Scene, config: SimConfig, *, variant_ids: np.ndarray | None = None):
        self.scene = scene
        self.config = config
        n = config.num_worlds
        wp.init()
        self.wp_device = wp.get_device(config.device)
        self.torch_device = torch.device(config.device)
        mjm = scene.mjm
        mjd = mujoco.MjData(mjm)
        mujoco.mj_forward(mjm, mjd)
        nconmax, njmax = default_capacity(scene)
        self.nconmax = nconmax if config.nconmax is None else config.nconmax
        self.njmax = njmax if config.njmax is None else config.njmax
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(mjm, batch_sizes={f: n for f in BATCHED_MODEL_FIELDS})
            self.d = mjw.put_data(mjm, mjd, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
        self.m.opt.warn_overflow = FAULT_OVERFLOWS  # no device printf for solver iteration limits
        if scene.config.box_box_primitive:
            # Read when the narrow phase is built: box pairs go to the analytic collider.
            self.m.opt.disableflags |= mjw.DisableBit.NATIVECCD
        self.group_candidates = scene.config.groups_candidates(config.device)
        if self.group_candidates:
            enable_grouped_candidates(self.d)
        self.data = WarpViews(self.d, DATA_VIEWS)
        self.contacts = WarpViews(self.d.contact, ("geom", "worldid", "dist"))
        self.model = WarpViews(self.m, BATCHED_MODEL_FIELDS)
        if variant_ids is None:
            variant_ids = (np.arange(n) + config.first_world) % scene.num_variants
        variant_ids = np.asarray(variant_ids, dtype=np.int64)
        if variant_ids.shape != (n,) or variant_ids.min() < 0 or variant_ids.max() >= scene.num_variants:
            raise ValueError(f"variant_ids must be {n} ints in [0, {scene.num_variants}), got {variant_ids}")
        self.variant_ids = torch.as_tensor(variant_ids, device=self.torch_device)
        self._write_variants()
        self.qpos0 = torch.as_tensor(mjm.qpos0, dtype=torch.float32, device=self.torch_device)
        self.nominal = {k: self.model.__getattr__(k).clone() for k in BATCHED_MODEL_FIELDS}

    # -- variants ---------------------------------------------------------------------------
    def _write_variants(self) -> None:
        """Writes each world's variant rows: every object geom (live or parked) and the body."""
        s = self.scene
        geoms = torch.as_tensor(s.object_geoms, device=self.torch_device)
        for name, kind in VARIANT_FIELDS:
            rows = torch.as_tensor(s.variant_rows[name], device=self.torch_device)[self.variant_ids]
            view = getattr(self.model, name)
            idx = geoms if kind == "geom" else s.object_body
            view[:, idx] = rows.reshape(view[:, idx].shape).to(view.dtype)
        self.refresh_object_constants()

    def refresh_object_constants(self, mask: torch.Tensor | None = None) -> None:
        """Recomputes the fields MuJoCo derives from the object's mass and inertia.

        The object is a free body whose parent is the world, so its subtree mass is its mass,
        the world's subtree mass is the hand's plus the object's, and its inverse weights are
        1/m (translation) and the mean of 1/I (rotation), as ``mj_setConst`` computes for a
        free body. Done in torch (not ``mujoco_warp.set_const``, which allocates and touches
        every world) so it can run inside the captured step for the reset worlds only.
        """
        s, m = self.scene, self.model
        b, dof = s.object_body, s.object_dof
        if mask is None:
            mask = torch.ones(self.config.num_worlds, dtype=torch.bool, device=self.torch_device)
        mass = m.body_mass[:, b]
        inv_rot = (1.0 / m.body_inertia[:, b]).mean(dim=-1)
        hand_mass = float(s.mjm.body_subtreemass[0] - s.mjm.body_mass[b])
        updates = (
            (m.body_subtreemass[:, b], mass),
            (m.body_subtreemass[:, 0], hand_mass + mass),
            (m.body_invweight0[:, b], torch.stack([1.0 / mass, inv_rot], dim=-1)),
            (m.dof_invweight0[:, dof:dof + 3], (1.0 / mass)[:, None].expand(-1, 3)),
            (m.dof_invweight0[:, dof + 3:dof + 6], inv_rot[:, None].expand(-1, 3)),
        )
        for view, value in updates:
            sel = mask.view(-1, *([1] * (view.dim() - 1)))
            view.copy_(torch.where(sel, value, view))

    # -- stepping ---------------------------------------------------------------------------
    def physics_step(self, after_substep: Callable[[], None] | None = None) -> None:
        """``substeps`` MuJoCo Warp steps, calling ``after_substep`` after each (metrics)."""
        with wp.ScopedDevice(self.wp_device):
            for _ in range(self.config.substeps):
                mjw.step(self.m, self.d)
                if after_substep is not None:
                    after_substep()

    def capture(self, fn: Callable[[], None], generators: tuple[torch.Generator, ...] = ()) -> Callable[[], None]:
        """Returns a callable that runs ``fn`` (torch + Warp work) as one CUDA graph.

        ``fn`` is run once eagerly first (compiles kernels, warms allocators). Every tensor
        ``fn`` reads or writes must outlive the graph and never be rebound. On the CPU, or with
        ``use_graph=False``, ``fn`` itself is returned.
        """
        if not self.config.graph:
            return fn
        fn()  # warm-up: Warp module loads and torch allocations happen outside the capture
        torch.cuda.synchronize(self.torch_device)
        graph = torch.cuda.CUDAGraph()
        for gen in generators:  # each replay then advances the generator instead of reusing draws
            graph.register_generator_state(gen)
        stream = torch.cuda.Stream(self.torch_device)
        wp_stream = wp.stream_from_torch(stream)
        with torch.cuda.graph(graph, stream=stream, capture_error_mode="thread_local"):
            with wp.ScopedStream(wp_stream, sync_enter=False):
                wp.capture_begin(stream=wp_stream, external=True)
                try:
                    fn()
                finally:
                    wp.capture_end(stream=wp_stream)
        log.info("captured the control step as a CUDA graph on %s", self.torch_device)
        return graph.replay

    # -- resets and faults -------------------------------------------------------------------
    def reset_worlds(self, mask: torch.Tensor, qpos: torch.Tensor, ctrl: torch.Tensor) -> None:
        """Sets the masked worlds to ``qpos`` at rest with PD targets ``ctrl``.

        Pure torch with ``torch.where`` (no host sync, no allocation of Warp arrays), so it
        can run inside a captured graph. ``qpos``: ``[num_worlds, nq]``; ``ctrl``:
        ``[num_worlds, 16]``; rows of unmasked worlds are ignored. Body, geom and site poses
        follow at the next step; call ``kinematics()`` to read them before that.
        """
        d = self.data
        mk = mask[:, None]
        d.qpos.copy_(torch.where(mk, qpos, d.qpos))
        d.ctrl.copy_(torch.where(mk, ctrl, d.ctrl))
        for name in ("qvel", "qacc", "qacc_warmstart", "qfrc_applied"):
            view = getattr(d, name)
            view.masked_fill_(mk, 0.0)
        d.xfrc_applied.masked_fill_(mask[:, None, None], 0.0)
        d.time.masked_fill_(mask, 0.0)
        d.overflow.masked_fill_(mask, 0)

    def kinematics(self) -> None:
        """Recomputes body, geom and site poses from ``qpos`` for every world (capturable)."""
        with wp.ScopedDevice(self.wp_device):
            mjw.kinematics(self.m, self.d)

    def faults(self) -> torch.Tensor:
        """``[num_worlds]`` bool: an overflow flag is set, or a state value is not finite or
        beyond ``MAX_STATE_VALUE`` (a divergence that stays finite for a few steps)."""
        d = self.data
        sane = (d.qpos.abs() <= MAX_STATE_VALUE).all(-1) & (d.qvel.abs() <= MAX_STATE_VALUE).all(-1)  # NaN: False
        return ((d.overflow & FAULT_OVERFLOWS) != 0) | ~sane

    def geom_contacts(self, geoms: torch.Tensor, other: int | np.ndarray | torch.Tensor, *,
                      max_dist: float = 0.0) -> torch.Tensor:
        """``[num_worlds, len(geoms)]`` bool: geom ``geoms[k]`` touches a geom of ``other``.

        ``other``: one geom id or several (e.g. ``scene.object_geoms``: the object, whichever
        of its geoms a world's variant collides with; as a tensor on the sim's device inside a
        captured graph). Reads MuJoCo Warp's pooled contact list on the device (no host sync),
        counting contacts with distance <= ``max_dist``.
        """
        c, n, dev = self.contacts, self.config.num_worlds, self.torch_device
        ngeom = self.scene.mjm.ngeom
        slot = torch.full((ngeom,), len(geoms), dtype=torch.long, device=dev)
        slot[geoms] = torch.arange(len(geoms), device=dev)
        is_other = torch.zeros(ngeom, dtype=torch.bool, device=dev)
        is_other[torch.as_tensor(other, dtype=torch.long, device=dev)] = True
        live = torch.arange(c.dist.shape[0], device=dev) < self.data.nacon[0]
        g1, g2 = c.geom[:, 0].long().clamp_min(0), c.geom[:, 1].long().clamp_min(0)
        k = torch.where(is_other[g2], slot[g1], torch.where(is_other[g1], slot[g2], len(geoms)))
        hit = (live & (c.dist <= max_dist)).float()
        count = torch.zeros(n, len(geoms) + 1, device=dev)
        count.index_put_((c.worldid.long().clamp(0, n - 1), k), hit, accumulate=True)
        return count[:, : len(geoms)] > 0

    # -- convenience views --------------------------------------------------------------------
    def object_pose(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Object position ``[N, 3]`` and quaternion (wxyz) ``[N, 4]`` from qpos."""
        a = self.scene.object_qpos
        return self.data.qpos[:, a:a + 3], self.data.qpos[:, a + 3:a + 7]

    def object_velocity(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Object linear and angular velocity ``[N, 3]`` each, both in the world frame.

        MuJoCo's free joint stores the angular velocity in the body frame; it is rotated here.
        """
        a = self.scene.object_dof
        _, quat = self.object_pose()
        return self.data.qvel[:, a:a + 3], quat_rotate(quat, self.data.qvel[:, a + 3:a + 6])
