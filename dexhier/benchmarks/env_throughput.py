"""Control steps/s of RotationEnv against raw physics of the same model, in one run.

Per world count: the env (TorchRL ``step_and_maybe_reset`` with random actions, the whole
control step in a CUDA graph), raw ``mujoco_warp.step`` ×6 of the same model captured as a
graph from the same grasp states with targets moving like the env's random actions (and, for
reference, held still), the env's captured step alone, physics alone against the env's step
from the very same states (``same_state_*``: the env's own cost without the workload
difference between its held grasps and the raw worlds), and classic MuJoCo (``mujoco.rollout``
on every CPU core) on the same model and states. Writes ``benchmarks/results/env_throughput/env_throughput-<card>-<date>.json``.

    python benchmarks/env_throughput.py --device cuda --worlds 1024 4096 16384
    python benchmarks/env_throughput.py --device cpu --worlds 8 --quick
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import mujoco
import numpy as np
import torch
from mujoco import rollout

from dexhier.benchmarks.common import print_table, results_dir, time_per_call, write_result
from dexhier.envs import RotationConfig, RotationEnv, SceneConfig
from dexhier.envs.allegro import HandConfig
from dexhier.envs.sim import BATCHED_MODEL_FIELDS, BatchedSim


def bench_env(env: RotationEnv, *, device: str, warmup: int, iters: int) -> float:
    td = env.reset()
    gen = torch.Generator(device=device).manual_seed(0)
    state = {"td": td}

    def step():
        t = state["td"]
        t["action"] = torch.rand(env.batch_size + (16,), generator=gen, device=device) * 2 - 1
        _, state["td"] = env.step_and_maybe_reset(t)

    return time_per_call(step, device=device, warmup=warmup, iters=iters)


def bench_env_graph(env: RotationEnv, *, device: str, warmup: int, iters: int) -> float:
    """The env's captured step and masked reset, driven without TorchRL: where its time goes.

    Fresh random actions every step; worlds whose episode ended are reset through the reset
    graph, as ``step_and_maybe_reset`` would, but without host syncs or TensorDicts.
    """
    env.reset()
    gen = torch.Generator(device=device).manual_seed(0)

    def step():
        env._action.uniform_(-1.0, 1.0, generator=gen)
        env._run_step()
        env._reset_mask.copy_(env._terminated | env._truncated)
        env._run_reset()

    return time_per_call(step, device=device, warmup=warmup, iters=iters)


class SimSnapshot:
    """Copies of the state a MuJoCo Warp step reads (everything else it derives from these)."""

    FIELDS = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "qfrc_applied", "xfrc_applied", "time")

    def __init__(self, sim: BatchedSim):
        self.sim = sim
        self.saved = {k: getattr(sim.data, k).clone() for k in self.FIELDS}

    def save(self) -> None:
        for k, v in self.saved.items():
            v.copy_(getattr(self.sim.data, k))

    def restore(self) -> None:
        for k, v in self.saved.items():
            getattr(self.sim.data, k).copy_(v)


def bench_physics_share(env: RotationEnv, *, device: str, warmup: int, iters: int) -> tuple[float, float]:
    """Seconds per control step of physics alone and of the env's step, from the same states.

    Each iteration snapshots the env's simulation state, runs only the 6 physics substeps (a
    graph captured on the env's own model, randomization included), restores the snapshot and
    runs the env's captured step and reset from it. The two see the same contacts, so
    ``1 - physics / env`` is the env's own cost, free of the workload difference between the
    env's held grasps and the raw baseline's worlds.
    """
    sim = env.sim
    env.reset()
    gen = torch.Generator(device=device).manual_seed(0)
    snap = SimSnapshot(sim)
    physics = sim.capture(sim.physics_step)
    snap.restore()
    cuda = device.startswith("cuda")

    def mark():
        if not cuda:
            return time.perf_counter()
        event = torch.cuda.Event(enable_timing=True)
        event.record()
        return event

    def seconds(a, b) -> float:
        return a.elapsed_time(b) / 1e3 if cuda else b - a

    t_phys, t_env = [], []
    for i in range(warmup + iters):
        env._action.uniform_(-1.0, 1.0, generator=gen)
        snap.save()
        m0 = mark()
        physics()
        m1 = mark()
        snap.restore()
        m2 = mark()
        env._run_step()
        env._reset_mask.copy_(env._terminated | env._truncated)
        env._run_reset()
        m3 = mark()
        if i >= warmup:
            if cuda:
                torch.cuda.synchronize()
            t_phys.append(seconds(m0, m1))
            t_env.append(seconds(m2, m3))
    return statistics.median(t_phys), statistics.median(t_env)


def raw_sim_like(env: RotationEnv) -> BatchedSim:
    """A bare simulation of the env's model: same sizes and per-world model rows."""
    sim = BatchedSim(env.scene, env.sim.config)
    for name in BATCHED_MODEL_FIELDS:
        getattr(sim.model, name).copy_(getattr(env.sim.model, name))
    return sim


def bench_raw(env: RotationEnv, *, device: str, warmup: int, iters: int, moving: bool, episode: int,
              fault_count: torch.Tensor | None = None) -> float:
    """Graph-captured ``mujoco_warp.step`` x6 from the env's grasp states, on the env's model.

    The raw worlds get the env's per-world model rows (object variant and the current draw of
    the physics randomization), so both simulate the same model.

    ``moving=False`` holds the targets still; ``moving=True`` moves them like the env's random
    actions (target += U(-1, 1)/24, clamped), so the contact solver sees the same kind of work.
    Each world goes back to its grasp every ``episode`` control steps (staggered across
    worlds): without it the objects fall out of the hand and the physics left is contact-free
    free fall, far cheaper than what the env simulates.

    ``fault_count`` (a 0-d long tensor on ``device``), if given, gains the number of faulted
    worlds (capacity overflow or non-finite state) after every step, warm-up included: the
    raw loop does not rewind them, so this says how often the env would have.
    """
    n = env.sim.config.num_worlds
    sim = raw_sim_like(env)
    start_qpos, start_ctrl = env.sim.data.qpos.clone(), env.sim.data.ctrl.clone()
    sim.reset_worlds(torch.ones(n, dtype=torch.bool, device=device), start_qpos, start_ctrl)
    gen = torch.Generator(device=device).manual_seed(0)
    noise = torch.zeros_like(sim.data.ctrl)
    clock = torch.arange(n, device=device) % episode  # staggered episode phases

    def step():
        if moving:
            noise.uniform_(-1.0 / 24.0, 1.0 / 24.0, generator=gen)
            sim.data.ctrl.copy_(torch.clamp(sim.data.ctrl + noise, env.joint_lo, env.joint_hi))
        sim.physics_step()
        if fault_count is not None:
            fault_count.add_(sim.faults().sum())
        clock.add_(1)
        sim.reset_worlds(clock % episode == 0, start_qpos, start_ctrl)

    run = sim.capture(step, (gen,))
    return time_per_call(run, device=device, warmup=warmup, iters=iters)


def bench_cpu_mujoco(env: RotationEnv, *, nstep: int, nbatch: int) -> float:
    mjm = env.scene.mjm
    nthread = os.cpu_count() or 1
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    qpos = env.sim.data.qpos[:nbatch].cpu().numpy().astype(np.float64)
    data = mujoco.MjData(mjm)
    states = np.zeros((len(qpos), mujoco.mj_stateSize(mjm, spec)))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        data.ctrl[:] = q[:16]
        mujoco.mj_getState(mjm, data, states[i], spec)
    ctrl = np.repeat(qpos[:, None, :16], nstep, axis=1)
    datas = [mujoco.MjData(mjm) for _ in range(nthread)]
    with rollout.Rollout(nthread=nthread) as r:
        r.rollout(mjm, datas, states, ctrl[:, :2])  # warm-up
        t0 = time.perf_counter()
        r.rollout(mjm, datas, states, ctrl)
        dt = time.perf_counter() - t0
    return len(qpos) * nstep / dt / env.sim.config.substeps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--worlds", type=int, nargs="+", default=None,
                   help="world counts (default: 1024 4096 16384 on CUDA, 8 32 on the CPU)")
    p.add_argument("--grasp-cache", default="default", help="'default', a path, or 'none'")
    p.add_argument("--quick", action="store_true", help="few iterations (sanity run)")
    p.add_argument("--iterations", type=int, default=SceneConfig().iterations, help="solver iterations")
    p.add_argument("--ls-iterations", type=int, default=SceneConfig().ls_iterations)
    p.add_argument("--ccd-iterations", type=int, default=None)
    p.add_argument("--no-multiccd", action="store_true", help="one contact point per convex pair")
    p.add_argument("--skip-cpu", action="store_true", help="skip the classic MuJoCo row")
    p.add_argument("--no-self-collision", action="store_true", help="finger links do not collide with each other")
    p.add_argument("--group-candidates", action=argparse.BooleanOptionalAction, default=None,
                   help="SceneConfig.group_candidates: narrow phase on type-sorted candidates "
                        "(default: the config's, on for CUDA)")
    p.add_argument("--tag", default="", help="suffix of the result file name")
    p.add_argument("--raw-episode", type=int, default=32,
                   help="raw physics: control steps before a world goes back to its grasp")
    p.add_argument("--out", default=str(results_dir("env_throughput")))
    args = p.parse_args()
    warmup, iters = (1, 2) if args.quick else (10, 50)
    if args.worlds is None:
        args.worlds = [1024, 4096, 16384] if args.device.startswith("cuda") else [8, 32]
        if args.device == "cpu":
            warmup, iters = 2, 5
    rows = []
    for n in args.worlds:
        cache = None if args.grasp_cache == "none" else args.grasp_cache
        scene = SceneConfig(iterations=args.iterations, ls_iterations=args.ls_iterations,
                            ccd_iterations=args.ccd_iterations, multiccd=not args.no_multiccd,
                            hand=HandConfig(self_collision=not args.no_self_collision),
                            group_candidates=args.group_candidates)
        env = RotationEnv(RotationConfig(num_worlds=n, device=args.device, grasp_cache=cache, scene=scene))
        t_env = bench_env(env, device=args.device, warmup=warmup, iters=iters)
        t_graph = bench_env_graph(env, device=args.device, warmup=warmup, iters=iters)
        t_raw = bench_raw(env, device=args.device, warmup=warmup, iters=iters, moving=True, episode=args.raw_episode)
        t_hold = bench_raw(env, device=args.device, warmup=warmup, iters=iters, moving=False, episode=args.raw_episode)
        t_same_phys, t_same_env = bench_physics_share(env, device=args.device, warmup=warmup, iters=iters)
        cpu = None if args.skip_cpu else bench_cpu_mujoco(env, nstep=60 if args.quick else 600, nbatch=min(n, 256))
        rows.append({
            "num_worlds": n,
            "iterations": args.iterations,
            "ls_iterations": args.ls_iterations,
            "ccd_iterations": int(env.scene.mjm.opt.ccd_iterations),
            "multiccd": scene.multiccd,
            "self_collision": scene.hand.self_collision,
            "group_candidates": env.sim.group_candidates,
            "raw_episode": args.raw_episode,
            "env_control_steps_per_s": n / t_env,
            "raw_control_steps_per_s": n / t_raw,
            "overhead": 1.0 - t_raw / t_env,
            "cpu_mujoco_control_steps_per_s": cpu,
            "env_graph_control_steps_per_s": n / t_graph,
            "same_state_physics_control_steps_per_s": n / t_same_phys,
            "same_state_env_graph_control_steps_per_s": n / t_same_env,
            "same_state_overhead": 1.0 - t_same_phys / t_same_env,
            # the whole TorchRL env against physics from its own states (two timing loops)
            "env_vs_same_state_physics_overhead": 1.0 - t_same_phys / t_env,
            "raw_hold_control_steps_per_s": n / t_hold,
            "sim_faults": int(env.fault_count.item()),
        })
        print_table(rows[-1:])
        del env
    path = write_result("env_throughput", args.device, rows, args.out, tag=args.tag)
    print_table(rows)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
