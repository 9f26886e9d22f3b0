"""Generate the grasp cache (HORA's procedure), batched over every world.

Each round, every world takes ``CANONICAL_POSE`` + ``noise``·U(−1, 1) (clamped to the joint
limits) as its pose and PD target, the object is dropped in at the hand centre with a random
orientation, and the hand holds still for ``settle_steps`` control steps. A world's final
state is kept as a grasp when every fingertip is within ``max_tip_distance`` of the object
centre, at least ``min_tip_contacts`` fingertips touch it, it stays above the drop height and
the physics reported no fault. Rounds repeat until each variant has ``per_variant`` grasps.

Usage::

    python -m dexhier.envs.grasps --out dexhier/envs/data/grasps_default.npz \\
        --device cuda --num-worlds 16384 --per-variant 1000
    python -m dexhier.envs.grasps --validate OLD.npz --out NEW.npz   # after a hand change
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import zlib
from dataclasses import asdict, dataclass

import numpy as np
import torch
from tqdm import tqdm

from dexhier.envs.allegro import JOINT_RANGES, HandConfig
from dexhier.envs.config import CANONICAL_POSE, HAND_CENTRE, InHandConfig
from dexhier.envs.grasp_cache import GraspCache, set_grasp_qpos
from dexhier.envs.objects import ALL_OBJECTS, ObjectSpec
from dexhier.envs.scene import SceneConfig, build_scene
from dexhier.envs.sim import BatchedSim, SimConfig
from dexhier.rotations import quat_normalize


@dataclass(frozen=True)
class GraspGenConfig:
    """Settings of the grasp search (stored in the cache for provenance).

    Args:
        noise: half-width of the uniform joint noise around the canonical pose (rad).
        settle_steps: control steps (20 Hz) the hand holds before the check.
        drop_offset: height above the hand centre where the object is released (m).
        max_tip_distance: every fingertip within this of the object centre (m).
        min_tip_contacts: fingertips that must touch the object.
        drop_height: the object must stay above this world height (m).
        per_variant: grasps to keep per variant.
        max_rounds: give up after this many rounds (raises if a variant is short).
    """

    noise: float = 0.25
    settle_steps: int = 50
    drop_offset: float = 0.0
    max_tip_distance: float = 0.1
    min_tip_contacts: int = 2
    drop_height: float = 0.52
    per_variant: int = 500
    max_rounds: int = 50

    def __post_init__(self) -> None:
        if self.per_variant < 1 or self.max_rounds < 1 or self.settle_steps < 1:
            raise ValueError("per_variant, max_rounds and settle_steps must be >= 1")
        if not 1 <= self.min_tip_contacts <= 4:
            raise ValueError(f"min_tip_contacts must be in 1..4, got {self.min_tip_contacts}")


def _random_quat(n: int, gen: torch.Generator, device) -> torch.Tensor:
    return quat_normalize(torch.randn(n, 4, generator=gen, device=device))


def _settle_runner(sim: BatchedSim, gen: GraspGenConfig, faulted: torch.Tensor):
    """The hold phase as one callable (a CUDA graph on CUDA): steps and accumulates faults."""

    def settle():
        for _ in range(gen.settle_steps):
            sim.physics_step()
            faulted.logical_or_(sim.faults())

    return sim.capture(settle)


def _one_round(sim: BatchedSim, gen: GraspGenConfig, rng: torch.Generator, settle, faulted: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """Runs one drop-and-hold round; returns (kept mask ``[N]``, states ``[N, 23]``)."""
    n, dev, s = sim.config.num_worlds, sim.torch_device, sim.scene
    lo = torch.as_tensor(JOINT_RANGES[:, 0], dtype=torch.float32, device=dev)
    hi = torch.as_tensor(JOINT_RANGES[:, 1], dtype=torch.float32, device=dev)
    pose = torch.tensor(CANONICAL_POSE, device=dev) + gen.noise * (2 * torch.rand(n, 16, generator=rng, device=dev) - 1)
    pose = torch.clamp(pose, lo, hi)
    qpos = sim.qpos0.expand(n, -1).clone()
    a = s.object_qpos
    centre = torch.tensor(HAND_CENTRE, device=dev)
    qpos[:, :16] = pose
    qpos[:, a:a + 3] = centre + torch.tensor([0.0, 0.0, gen.drop_offset], device=dev)
    qpos[:, a + 3:a + 7] = _random_quat(n, rng, dev)
    sim.reset_worlds(torch.ones(n, dtype=torch.bool, device=dev), qpos, pose)
    faulted.zero_()
    settle()
    pos, quat = sim.object_pose()
    sim_tips = sim.data.site_xpos[:, torch.as_tensor(s.fingertip_sites, device=dev)]
    near = ((sim_tips - pos[:, None]).norm(dim=-1) < gen.max_tip_distance).all(-1)
    tips, obj = (torch.as_tensor(g, device=dev) for g in (s.fingertip_geoms, s.object_geoms))
    touching = sim.geom_contacts(tips, obj, max_dist=1e-3)  # with whichever object geom is live
    kept = near & (touching.sum(-1) >= gen.min_tip_contacts) & (pos[:, 2] > gen.drop_height) & ~faulted
    state = torch.cat([sim.data.qpos[:, :16], pos, quat], dim=-1)
    return kept, state


def generate_grasps(scene_cfg: SceneConfig, gen: GraspGenConfig, *, num_worlds: int, device: str,
                    seed: int = 0, progress: bool = True) -> GraspCache:
    """Searches grasps for every variant of ``scene_cfg``; see the module docstring."""
    scene = build_scene(scene_cfg)
    sim = BatchedSim(scene, SimConfig(num_worlds=num_worlds, device=device))
    rng = torch.Generator(device=sim.torch_device).manual_seed(seed)
    found: dict[int, list[np.ndarray]] = {v: [] for v in range(scene.num_variants)}
    ids = sim.variant_ids
    attempts = 0
    bar = tqdm(total=gen.per_variant * scene.num_variants, desc="grasps", disable=not progress)
    t0 = time.time()
    faulted = torch.zeros(num_worlds, dtype=torch.bool, device=sim.torch_device)
    settle = _settle_runner(sim, gen, faulted)
    for _ in range(gen.max_rounds):
        kept, state = _one_round(sim, gen, rng, settle, faulted)
        attempts += num_worlds
        kept_np, state_np, ids_np = kept.cpu().numpy(), state.cpu().numpy(), ids.cpu().numpy()
        before = sum(min(len(np.concatenate(f)) if f else 0, gen.per_variant) for f in found.values())
        for v in range(scene.num_variants):
            found[v].append(state_np[kept_np & (ids_np == v)])
        after = sum(min(len(np.concatenate(f)), gen.per_variant) for f in found.values())
        bar.update(after - before)
        if all(len(np.concatenate(f)) >= gen.per_variant for f in found.values()):
            break
    bar.close()
    grasps, scales = {}, {}
    tried = np.bincount(ids.cpu().numpy(), minlength=scene.num_variants) * (attempts // num_worlds)
    for v, variant in enumerate(scene.variants):
        rows = np.concatenate(found[v])
        if len(rows) < gen.per_variant:
            raise RuntimeError(
                f"only {len(rows)} grasps of {int(tried[v])} tried held {variant.mesh_name} ({gen.per_variant} "
                f"wanted, {gen.max_rounds} rounds of {num_worlds} worlds); raise max_rounds or num_worlds, "
                "relax the checks (min_tip_contacts), or check the object: one the hand can hold has a largest "
                "extent of about 5-8 cm and is not much flatter than a puck"
            )
        grasps[variant.mesh_name] = rows[: gen.per_variant]
        scales[variant.mesh_name] = variant.scale
    settings = {"generator": asdict(gen), "scene_seed": scene_cfg.seed, "scale_jitter": scene_cfg.scale_jitter,
                "seed": seed, "attempts": attempts, "seconds": round(time.time() - t0, 1),
                "device": device, "num_worlds": num_worlds}
    return GraspCache(grasps, scales, settings)


def user_object_grasps(scene_cfg: SceneConfig, spec: ObjectSpec, *, device: str,
                       progress: bool = False) -> GraspCache:
    """The grasps of a user object (``ObjectSpec``) in the physics of ``scene_cfg``: read from
    ``spec.grasp_cache_path()``, or generated there (``spec.grasps_per_variant`` per variant,
    on ``device``) when that file does not exist.

    Raises:
        ValueError: the file was made for another mesh, size or scale; delete it to regenerate.
        RuntimeError: too few grasps held (how many of how many tried, and what to try).
    """
    cfg = dataclasses.replace(scene_cfg, objects=(), user_objects=(spec,))
    path = spec.grasp_cache_path()
    key = _user_object_key(spec, cfg)
    if path.exists():
        cache = GraspCache.load(path)
        if cache.settings.get("user_object") != key:
            raise ValueError(
                f"grasp cache {path} was made for another mesh, size, scales, collision or scene seed of {spec.name!r} "
                f"({cache.settings.get('user_object')} vs {key}); delete it to generate grasps again, or set "
                "ObjectSpec.grasp_cache to another file"
            )
        return cache
    gen = GraspGenConfig(per_variant=spec.grasps_per_variant)
    cache = generate_grasps(cfg, gen, num_worlds=spec.grasp_worlds, device=device, progress=progress)
    cache.settings["user_object"] = key
    cache.save(path)
    return cache


def _user_object_key(spec: ObjectSpec, cfg: SceneConfig) -> dict:
    """What a user object's grasps depend on, as stored in its cache."""
    asset = spec.asset(max_hull_vertices=cfg.hull_vertices)
    key = {"name": spec.name, "mesh_crc": _crc(asset.mesh.vertices), "nominal_size": spec.nominal_size,
           "scales": list(spec.scales), "soft": spec.soft, "scene_seed": cfg.seed, "scale_jitter": cfg.scale_jitter,
           "hull_vertices": cfg.hull_vertices}
    if spec.collision != "hull":  # a hull's key stays as it was before decompositions existed
        key["collision"] = spec.collision
        key["decomposition"] = dataclasses.asdict(spec.decomposition)
        # the parts themselves: a decomposition redone (another CoACD build) invalidates the grasps
        key["parts_crc"] = _crc(*asset.parts)
    return key


def _crc(*arrays: np.ndarray) -> int:
    """CRC-32 of the arrays' float64 bytes, one after the other."""
    return int(zlib.crc32(b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in arrays)))


def validate_grasps(cache: GraspCache, scene_cfg: SceneConfig, *, hold_steps: int, drop_height: float,
                    batch: int, device: str, drop_depth: float = 0.04, drop_radius: float = 0.12,
                    progress: bool = True) -> GraspCache:
    """Keeps the grasps that hold their object for ``hold_steps`` control steps.

    Each grasp is simulated with its joint positions as held PD targets (no randomization,
    no pushes); it is kept when the object ends above ``drop_height``, no more than
    ``drop_depth`` below where it started, within ``drop_radius`` of the hand centre, and the
    physics reported no fault. Use it after a change to the hand or the objects. The depth and
    radius checks are stricter than an episode's termination (height only): a grasp whose object
    sinks onto the palm or slides to the hand's edge within 2 s is a poor start.

    The result holds the variants of ``scene_cfg`` only. Its settings record this check under
    ``validated`` (with the physics switches it ran under) and append the cache's earlier
    checks to ``validated_before``.
    """
    scene = build_scene(scene_cfg)
    pairs = [(v, i) for v, var in enumerate(scene.variants) for i in range(len(cache.grasps[var.mesh_name]))]
    kept: dict[str, list[np.ndarray]] = {var.mesh_name: [] for var in scene.variants}
    centre = torch.tensor(HAND_CENTRE)
    bar = tqdm(total=len(pairs), desc="validate", disable=not progress)
    for start in range(0, len(pairs), batch):
        chunk = pairs[start:start + batch]
        ids = np.array([v for v, _ in chunk])
        rows = np.stack([cache.grasps[scene.variants[v].mesh_name][i] for v, i in chunk])
        sim = BatchedSim(scene, SimConfig(num_worlds=len(chunk), device=device), variant_ids=ids)
        g = torch.as_tensor(rows, device=sim.torch_device)
        qpos = set_grasp_qpos(sim.qpos0.expand(len(chunk), -1).clone(), g, scene.object_qpos)
        faulted = torch.zeros(len(chunk), dtype=torch.bool, device=sim.torch_device)
        hold = _settle_runner(sim, GraspGenConfig(settle_steps=hold_steps), faulted)
        sim.reset_worlds(torch.ones(len(chunk), dtype=torch.bool, device=sim.torch_device), qpos, qpos[:, :16])
        faulted.zero_()  # the runner's CUDA warm-up may have stepped the worlds: start clean
        hold()
        pos, _ = sim.object_pose()
        ok = ((pos[:, 2] > drop_height) & (pos[:, 2] > g[:, 18] - drop_depth)
              & ((pos[:, :2] - centre[:2].to(pos.device)).norm(dim=-1) < drop_radius) & ~faulted).cpu().numpy()
        for (v, _), row, good in zip(chunk, rows, ok, strict=True):
            if good:
                kept[scene.variants[v].mesh_name].append(row)
        bar.update(len(chunk))
    bar.close()
    grasps = {k: np.stack(v) if v else np.zeros((0, 23), np.float32) for k, v in kept.items()}
    total, n_kept = len(pairs), sum(len(v) for v in grasps.values())
    earlier = cache.settings.get("validated_before", [])
    earlier = [earlier] if isinstance(earlier, dict) else list(earlier)  # one earlier check: a dict
    if "validated" in cache.settings:
        earlier.append(cache.settings["validated"])
    settings = {**cache.settings, "validated": {"hold_steps": hold_steps, "drop_height": drop_height,
                                                "drop_depth": drop_depth, "drop_radius": drop_radius,
                                                "kept": n_kept, "of": total, "device": device, "batch": batch,
                                                "objects": list(scene_cfg.object_names),
                                                "multiccd": scene_cfg.multiccd,
                                                "box_box_primitive": scene_cfg.box_box_primitive,
                                                "self_collision": scene_cfg.hand.self_collision,
                                                "hull_vertices": scene_cfg.hull_vertices,
                                                "round_primitives": scene_cfg.round_primitives,
                                                "cone": scene_cfg.cone, "impratio": scene_cfg.impratio}}
    if earlier:
        settings["validated_before"] = earlier
    return GraspCache(grasps, {k: cache.scales[k] for k in grasps}, settings)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output .npz path")
    p.add_argument("--objects", nargs="+", default=list(ALL_OBJECTS))
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--num-worlds", type=int, default=4096)
    p.add_argument("--per-variant", type=int, default=500)
    p.add_argument("--max-rounds", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--validate", metavar="CACHE", help="re-check an existing cache (keep what holds) instead")
    p.add_argument("--hold-steps", type=int, default=40, help="with --validate: control steps to hold")
    p.add_argument("--sample", type=int, default=None,
                   help="with --validate: check only the first N grasps of each variant (a quick hold rate)")
    p.add_argument("--no-multiccd", action="store_true", help="physics with SceneConfig(multiccd=False)")
    p.add_argument("--no-self-collision", action="store_true", help="physics with HandConfig(self_collision=False)")
    p.add_argument("--hull-vertices", type=int, default=SceneConfig.hull_vertices,
                   help="object collision-hull budget, SceneConfig(hull_vertices=...)")
    p.add_argument("--no-round-primitives", action="store_true",
                   help="physics with SceneConfig(round_primitives=False): cylinders and balls collide as hulls")
    args = p.parse_args(argv)
    scene_cfg = SceneConfig(objects=tuple(args.objects), multiccd=not args.no_multiccd,
                            hand=HandConfig(self_collision=not args.no_self_collision),
                            hull_vertices=args.hull_vertices, round_primitives=not args.no_round_primitives)
    if args.validate:
        env_defaults = InHandConfig()  # the env's own drop height
        cache = GraspCache.load(args.validate)
        if args.sample is not None:
            cache = cache.first(args.sample)
        cache = validate_grasps(cache, scene_cfg,
                                hold_steps=args.hold_steps, drop_height=env_defaults.drop_height,
                                batch=args.num_worlds, device=args.device)
        cache.save(args.out)
        v = cache.settings["validated"]
        print(f"kept {v['kept']} of {v['of']} grasps -> {args.out}")
        return
    cache = generate_grasps(scene_cfg,
                            GraspGenConfig(per_variant=args.per_variant, max_rounds=args.max_rounds),
                            num_worlds=args.num_worlds, device=args.device, seed=args.seed)
    cache.save(args.out)
    print(f"wrote {sum(len(g) for g in cache.grasps.values())} grasps for {len(cache.grasps)} variants "
          f"to {args.out} ({cache.settings['attempts']} attempts, {cache.settings['seconds']} s)")


if __name__ == "__main__":
    main()
