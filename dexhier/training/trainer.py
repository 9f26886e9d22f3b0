"""The training loop shared by every stage: collect → learn → log → checkpoint, resumable.

A stage supplies :class:`StageParts` (env, collection policy, learner, modules to save);
:func:`train` runs it under a :class:`LoopConfig`.

Exact resume. The env's physics state cannot be saved, so training is cut into *segments* of
``checkpoint_every`` iterations. Every segment starts the same way, whether the run is fresh,
uninterrupted or resumed: torch's generator and the env are seeded from ``(seed, iteration)``
and a new ``Collector`` resets every world. A checkpoint is written at each segment boundary,
so ``resume`` from it continues exactly as the uninterrupted run did. A stop for the
wall-clock budget (``max_minutes``) checkpoints mid-segment; resuming from that one restarts
the segment there (marked ``exact_resume=False``, with a warning).

The price of exact resume is that every world restarts from a fresh grasp at each segment,
which shows as a saw-tooth in episode length and reward. ``exact_resume=False`` keeps one
collector (and the worlds' episodes) running for the whole run and still checkpoints every
``checkpoint_every`` iterations; resuming such a checkpoint restarts the env there (with a
warning), so the resumed run is close to, not identical with, an uninterrupted one.

Several ranks (torchrun, ``dexhier.distributed``). Each rank runs its own env and collector and
the learners average their gradients, so a batch, the frame counts and ``total_frames`` are
those of all ranks together. Each rank seeds its segments with its own
``rank_seed(segment_seed(...))`` (rank 0's is a single process's). At the start every rank
takes rank 0's networks (or loads the same checkpoint) and checks that it holds rank 0's
state. Rank 0 alone shows progress, logs, films and writes the checkpoints, the curve and the
config; the logged metrics are the means over the ranks (``mean_over_ranks``), so a diverged
update stops every rank at once, and rank 0's clock decides the wall-clock stop for all. A
checkpoint records the ranks that wrote it; it resumes on any number of ranks whose batch has
the same frames (the refusal says why otherwise), and exactly only on as many ranks as wrote it.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm.auto import tqdm

from dexhier import distributed
from dexhier.training.checkpoint import (
    LATEST,
    config_differences,
    git_revision,
    load_checkpoint,
    remove_stale_temporaries,
    resolve_resume,
    save_checkpoint,
)
from dexhier.training.episode_metrics import batch_metrics
from dexhier.training.phase_clock import PhaseClock
from dexhier.training.run_logging import trim_csv_logs

EXPLORATION = {"random": ExplorationType.RANDOM, "deterministic": ExplorationType.DETERMINISTIC}


def exploration_type(name: str) -> ExplorationType:
    """TorchRL's exploration type for ``name`` ("random" or "deterministic")."""
    if name not in EXPLORATION:
        raise ValueError(f"exploration={name!r}; choose one of {sorted(EXPLORATION)}")
    return EXPLORATION[name]


class Learner(Protocol):
    """What the loop needs from a stage's optimiser (``PPOLearner``, ``SkillDistiller``, …)."""

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]: ...
    def state_dict(self) -> dict: ...
    def load_state_dict(self, state: dict) -> None: ...


@dataclass
class StageParts:
    """Everything stage-specific the loop runs.

    Args:
        env: the (transformed, already batched) env.
        policy: the module the collector runs (writes ``"action"``).
        learner: consumes each collected batch.
        modules: networks saved by name in every checkpoint (what later stages load).
        metrics: batch → logged statistics (default :func:`batch_metrics`).
        extra: plain data stored in every checkpoint (e.g. the network specs later stages
            rebuild the modules from).
        video_env: builds a small env like ``env`` (its world 0 is filmed) for the rollout
            videos of ``LoopConfig.video_every``; built on the first video, then kept.
    """

    env: EnvBase
    policy: TensorDictModuleBase
    learner: Learner
    modules: dict[str, nn.Module]
    metrics: Callable[[TensorDictBase], dict[str, torch.Tensor]] = batch_metrics
    extra: dict = field(default_factory=dict)
    video_env: Callable[[], EnvBase] | None = None


@dataclass(frozen=True, kw_only=True)
class LoopConfig:
    """The loop's options (a stage config extends them, so they are its top-level keys)."""

    total_frames: int
    """Env frames (worlds × steps) to train for."""
    checkpoint_every: int
    """Iterations per segment: the checkpoint interval (see the module docstring)."""
    out_dir: str
    """Run folder (checkpoints, curve.csv/json, config.yaml); a fresh run (``resume=None``)
    refuses one that already holds a checkpoint."""
    horizon: int = 8
    """Control steps per world per iteration: a batch is num_worlds × horizon frames."""
    seed: int = 0
    """Base seed of every segment."""
    resume: str | None = None
    """None, "auto", "latest" or a checkpoint path (see ``checkpoint.resolve_resume``)."""
    max_minutes: float | None = None
    """Wall-clock budget of the training loop (start-up not counted); the loop checkpoints and
    stops when it is spent."""
    stop_by: float | None = None
    """Unix time (``time.time()``) after which the loop checkpoints and stops, whichever of this
    and ``max_minutes`` comes first: a hard end, start-up included, for a process that an outside
    time limit would otherwise kill before its final checkpoint (training legs set it)."""
    log_every: int = 1
    """Iterations between logged rows (each costs one host sync)."""
    exploration: str = "random"
    """"random" (sample) or "deterministic" (mode) actions during collection."""
    progress: bool = True
    """Show a tqdm bar."""
    keep_checkpoints: bool = False
    """Keep ``ckpt_<it>.pt`` files besides ``latest.pt``."""
    video_every: int = 0
    """Every this many iterations, log a rendered video of the policy (deterministic,
    ``video_steps`` control steps of ``StageParts.video_env``'s world 0); 0: off. Needs an
    OpenGL backend (``dexhier.envs.video``)."""
    video_steps: int = 100
    """Control steps per video."""
    crash_after_iteration: int | None = None
    """Testing aid: hard-exit (``os._exit``, like a kill) right after this iteration, without
    a final checkpoint; with several ranks only the last rank exits, and the others stop as
    after a killed rank."""
    check_ranks: bool = False
    """With several ranks, check after every update that every rank holds rank 0's networks
    and learner state bit for bit (a broadcast of every tensor; a debugging aid). Without
    torchrun it does nothing."""
    exact_resume: bool = True
    """Reset the env at every segment so a resumed run equals an uninterrupted one (see the
    module docstring); False runs the episodes through."""

    def __post_init__(self) -> None:
        if self.total_frames < 1 or self.horizon < 1:
            raise ValueError(f"total_frames and horizon must be >= 1, got {self.total_frames}, {self.horizon}")
        if self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError("checkpoint_every and log_every must be >= 1 iterations")
        exploration_type(self.exploration)  # raises on an unknown name
        if self.video_every < 0 or self.video_steps < 1:
            raise ValueError(f"video_every must be >= 0 (0: off) and video_steps >= 1, got {self.video_every}, "
                             f"{self.video_steps}")
        if self.max_minutes is not None and self.max_minutes <= 0:
            raise ValueError(f"max_minutes must be > 0 (or None for no budget), got {self.max_minutes}")


@dataclass(frozen=True)
class _Run:
    """A loop config with what the loop derives for it: the batch size (``frames_per_batch``
    over all ranks, ``rank_frames`` on this one) and the recorded config."""

    loop: LoopConfig
    frames_per_batch: int
    config: dict
    rank_frames: int = 0

    @property
    def iterations(self) -> int:
        return self.loop.total_frames // self.frames_per_batch


def segment_seed(seed: int, iteration: int) -> int:
    """The seed a segment starting at ``iteration`` uses (torch generator and env)."""
    return (seed * 1_000_003 + iteration * 7_919) % (2**31 - 1)


@dataclass
class TrainResult:
    iterations: int
    frames: int
    curve: list[dict]
    checkpoint: Path | None
    stopped_early: bool


def _state(parts: StageParts, run: _Run, iteration: int, curve: list[dict], exact: bool) -> dict:
    return {
        "iteration": iteration, "frames": iteration * run.frames_per_batch, "exact_resume": exact,
        "learner": parts.learner.state_dict(), "modules": {k: m.state_dict() for k, m in parts.modules.items()},
        "curve": curve, "config": run.config, "git": git_revision(), "extra": parts.extra,
        "world_size": distributed.world_size(),
    }  # fmt: skip


def _state_tensors(parts: StageParts) -> dict[str, torch.Tensor]:
    """Every tensor of the modules' and the learner's state, by a dotted name (the same on every rank)."""
    found: dict[str, torch.Tensor] = {}

    def walk(node, name: str) -> None:
        if isinstance(node, torch.Tensor):
            found[name] = node
        elif isinstance(node, dict):
            for key, value in node.items():
                walk(value, f"{name}.{key}")
        elif isinstance(node, list | tuple):
            for i, value in enumerate(node):
                walk(value, f"{name}.{i}")

    walk({k: m.state_dict() for k, m in parts.modules.items()}, "modules")
    walk(parts.learner.state_dict(), "learner")
    return found


def _start_in_step(parts: StageParts, *, resumed: bool) -> None:
    """Several ranks: a fresh run takes rank 0's networks and learner state (each rank drew its
    own initialisation); a resumed one loaded the same checkpoint. Either way, check that every
    rank now holds rank 0's state."""
    if distributed.world_size() == 1:
        return
    if not resumed:  # the state dicts' tensors share the modules' storage: the broadcast lands in them
        distributed.broadcast_tensors_(_state_tensors(parts).values())
    distributed.check_same(_state_tensors(parts), what="at the start")


def write_curve(curve: list[dict], out_dir: str | Path) -> None:
    """Write ``curve.json`` and ``curve.csv`` (one row per logged iteration)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "curve.json").write_text(json.dumps(curve, indent=1) + "\n")
    if curve:
        cols = list(dict.fromkeys(k for row in curve for k in row))
        lines = [",".join(cols)] + [",".join(str(row.get(c, "")) for c in cols) for row in curve]
        (out_dir / "curve.csv").write_text("\n".join(lines) + "\n")


def _save(parts: StageParts, run: _Run, iteration: int, curve: list[dict], *, exact: bool,
          metrics: dict, last: Path | None) -> Path:
    """Checkpoint at ``iteration`` and the curve files; returns the checkpoint's path. Refuses
    (:func:`_refuse_divergence`) when the iteration's ``metrics`` (means over the ranks) show a
    diverged update, so ``last`` (the previous checkpoint) stays the newest. Only rank 0 writes."""
    _refuse_divergence(distributed.mean_over_ranks(metrics), iteration, last)
    if not distributed.is_main():
        return Path(run.loop.out_dir) / LATEST
    checkpoint = save_checkpoint(_state(parts, run, iteration, curve, exact=exact), run.loop.out_dir,
                                 iteration=iteration, keep_every=run.loop.keep_checkpoints)  # fmt: skip
    write_curve(curve, run.loop.out_dir)
    return checkpoint


# Options a resumed run may change: they steer the run (how long, where to log), not its result.
RUN_CONTROL_KEYS = frozenset({"resume", "out_dir", "total_frames", "max_minutes", "stop_by", "logger", "progress", "log_every",
                              "run_name", "wandb_project", "crash_after_iteration", "keep_checkpoints",
                              "video_every", "video_steps", "check_ranks", "dist_timeout_minutes"})


def _changed_options(state: dict, run: _Run, *, added: bool = True) -> list[str]:
    diff = config_differences(state.get("config") or {}, run.config or {}, added=added)
    return [d for d in diff if d.split(":", 1)[0].split(".", 1)[0] not in RUN_CONTROL_KEYS]


def _resume(parts: StageParts, run: _Run) -> tuple[int, list[dict], Path | None]:
    path = resolve_resume(run.loop.resume, run.loop.out_dir)
    if path is None:
        return 0, [], None
    state = load_checkpoint(path, map_location=parts.env.device)
    try:
        parts.learner.load_state_dict(state["learner"])
        for name, module in parts.modules.items():
            module.load_state_dict(state["modules"][name])
    except (RuntimeError, KeyError) as err:
        raise ValueError(
            f"cannot resume from {path}: its networks do not fit this run's ({type(err).__name__}: "
            f"{str(err).splitlines()[0]}). Config keys that differ (checkpoint -> now): "
            f"{'; '.join(_changed_options(state, run)) or 'none recorded'}. Resume with the "
            "checkpoint's settings, or start a new run in another out_dir."
        ) from err
    changed = _changed_options(state, run, added=False)
    newer = [d for d in _changed_options(state, run) if d not in changed]
    if newer:  # options this version has and the checkpoint's did not: their values apply from here on
        warnings.warn(f"{path} predates these options, which the resumed run now applies: {'; '.join(newer)}",
                      stacklevel=2)
    if changed:
        # the optimizer, the learning rate and the env's seeding come from the checkpoint: a changed
        # hyperparameter would be half applied, and the run would match neither configuration
        raise ValueError(
            f"cannot resume from {path} with other options; resume= continues the same run. Differing "
            f"(checkpoint -> now): {'; '.join(changed)}. Only {', '.join(sorted(RUN_CONTROL_KEYS))} may "
            "change on resume; to change the others, start a new run in another out_dir."
        )
    _check_ranks_of(state, run, path)
    if not state.get("exact_resume", True):
        warnings.warn(f"{path} was written mid-segment (wall-clock stop): the resumed run restarts the env there "
                      "and will not match an uninterrupted run bit for bit", stacklevel=2)
    if distributed.is_main():
        print(f"[dexhier] resumed from {path} at iteration {state['iteration']}")
    return int(state["iteration"]), list(state.get("curve", [])), Path(path)


def _check_ranks_of(state: dict, run: _Run, path) -> None:
    """Refuse a checkpoint whose batch (over all its ranks) had other frames than this run's: its
    iterations and frame counts would not line up. Warn when it was written by another number of
    ranks with the same batch: the run goes on from it, but the ranks' worlds are split and
    seeded otherwise than in the run that wrote it."""
    iteration, ranks, now = int(state["iteration"]), int(state.get("world_size", 1)), distributed.world_size()
    if iteration > 0 and "frames" in state:
        theirs = int(state["frames"]) // iteration
        if theirs != run.frames_per_batch:
            raise ValueError(
                f"cannot resume from {path} on {now} rank(s): it was written by {ranks} rank(s) whose batch held "
                f"{theirs} frames (worlds x horizon over all ranks), and this run's holds {run.frames_per_batch}, "
                "so its iterations and frame counts would not line up. A run whose every rank runs num_worlds worlds "
                f"(rank_worlds=each) resumes on {ranks} rank(s); one whose ranks share num_worlds "
                "(rank_worlds=split) resumes on any number of ranks.")
    if ranks != now:
        warnings.warn(f"{path} was written by {ranks} rank(s) and resumes on {now}: the training goes on from it, but "
                      "the worlds are split and seeded otherwise, so it will not match a run that kept "
                      f"{ranks} rank(s)", stacklevel=3)


def stage_collector(parts: StageParts, *, frames_per_batch: int, total_frames: int,
                    exploration: str = "random") -> Collector:
    """The Collector every stage (and every stage benchmark) runs ``parts`` with.

    ``track_traj_ids=False``: TorchRL's trajectory ids cost three host syncs per step on CUDA
    (``done.any()``, the count of new ids and the last id read back); nothing here reads them,
    and episode ends come from ``"done"``.
    The env stack already holds the policy's primers, so the collector adds none.
    """
    return Collector(parts.env, parts.policy, frames_per_batch=frames_per_batch, total_frames=total_frames,
                     exploration_type=exploration_type(exploration), track_traj_ids=False,
                     auto_register_policy_transforms=False)  # fmt: skip


def _refuse_divergence(metrics: dict, iteration: int, checkpoint) -> None:
    """Raise when a loss or the gradient norm is no longer finite (the update diverged).

    Read only where the loop syncs anyway (log points, before a checkpoint), so training
    stops within ``log_every`` iterations and never writes non-finite weights over a good
    checkpoint. Other metrics may be NaN legitimately (no episode ended in the batch).
    """
    bad = [k for k, v in metrics.items()
           if (k.startswith("loss") or k == "grad_norm") and not math.isfinite(float(v))]  # fmt: skip
    if bad:
        raise FloatingPointError(
            f"training diverged at iteration {iteration}: {', '.join(sorted(bad))} not finite. The last "
            f"checkpoint ({checkpoint or 'none yet'}) predates it; lower the learning rate or max_grad_norm "
            "and run again (resume= continues from that checkpoint)."
        )


def _log_row(it: int, frames_per_batch: int, times: dict[str, float], metrics: dict) -> dict:
    """One curve row; NaN metrics (e.g. no episode ended in the batch) become None."""
    row = {"iteration": it, "frames": it * frames_per_batch, **times}
    row.update({k: float(v) for k, v in metrics.items()})
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


class RolloutVideo:
    """Films ``parts.policy`` on world 0 of ``parts.video_env()`` for the logger (deterministic
    actions); the env is built on the first call and kept."""

    def __init__(self, parts: StageParts, *, steps: int) -> None:
        if parts.video_env is None:
            raise ValueError("video_every > 0 but this stage provides no video_env; set video_every=0")
        self.parts, self.steps, self.env = parts, steps, None

    @torch.no_grad()
    def log(self, logger, *, step: int) -> None:
        from dexhier.envs.video import RolloutRecorder, VideoConfig, frames_to_video_tensor

        if self.env is None:
            self.env = self.parts.video_env()
        policy = self.parts.policy
        with RolloutRecorder(self.env, world=0, config=VideoConfig(width=320, height=240)) as recorder:
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                td = self.env.reset()
                for _ in range(self.steps):
                    td = policy(td)
                    recorder.record(td)
                    _, td = self.env.step_and_maybe_reset(td)
            logger.log_video("rollout", frames_to_video_tensor(recorder.frames), step=step, fps=recorder.fps)


def train(parts: StageParts, loop: LoopConfig, *, config: dict | None = None, logger=None) -> TrainResult:
    """Run the loop (see the module docstring); returns the curve and the last checkpoint.

    Args:
        parts: what the stage runs; a batch is its env's worlds × ``loop.horizon`` frames.
        loop: the loop's options.
        config: the run's full config, written to ``out_dir/config.yaml`` once the resume (if
            any) has succeeded, saved in each checkpoint and compared with a resumed
            checkpoint's (only the keys of ``RUN_CONTROL_KEYS`` may differ).
        logger: a TorchRL logger (``run_logging.make_logger``) or None.
    """
    main, ranks = distributed.is_main(), distributed.world_size()
    rank_frames = parts.env.batch_size.numel() * loop.horizon
    run = _Run(loop, frames_per_batch=rank_frames * ranks, config=dict(config or {}), rank_frames=rank_frames)
    if loop.total_frames < run.frames_per_batch:
        raise ValueError(f"total_frames ({loop.total_frames}) is less than one batch of {run.frames_per_batch} "
                         "frames (worlds x horizon" + (f" x {ranks} ranks)" if ranks > 1 else ")"))
    if main:
        remove_stale_temporaries(loop.out_dir)  # left by a run killed while writing a checkpoint
    start, curve, checkpoint = _resume(parts, run)
    _start_in_step(parts, resumed=checkpoint is not None)
    trim_csv_logs(logger, after_step=start * run.frames_per_batch)
    if run.config and main:  # only now: a failed resume must not overwrite the run's recorded config
        Path(loop.out_dir).mkdir(parents=True, exist_ok=True)
        (Path(loop.out_dir) / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(run.config)))
    frames_per_batch = run.frames_per_batch
    total, it, t_start = run.iterations, start, time.perf_counter()
    # one deadline on the loop's clock: the sooner of max_minutes from now and stop_by
    ends = ([t_start + 60.0 * loop.max_minutes] if loop.max_minutes is not None else []) + (
        [t_start + loop.stop_by - time.time()] if loop.stop_by is not None else [])
    deadline = min(ends, default=None)

    def budget_spent() -> bool:  # rank 0's clock decides for every rank
        return deadline is not None and distributed.rank0_decides(time.perf_counter() > deadline)

    bar = tqdm(total=total, initial=start, desc=Path(loop.out_dir).name, disable=not (loop.progress and main))
    stopped, metrics = False, {}
    video = RolloutVideo(parts, steps=loop.video_steps) if loop.video_every and logger is not None and main else None
    crash_here = distributed.rank() == ranks - 1
    try:
        while it < total and not stopped:
            # this collector's last iteration: the next checkpoint boundary, or the run's end
            seg_end = min((it // loop.checkpoint_every + 1) * loop.checkpoint_every, total) if loop.exact_resume else total
            seed = distributed.rank_seed(segment_seed(loop.seed, it))
            torch.manual_seed(seed)
            parts.env.set_seed(seed)
            collector = stage_collector(parts, frames_per_batch=rank_frames,
                                        total_frames=(seg_end - it) * rank_frames,
                                        exploration=loop.exploration)  # fmt: skip
            clock = PhaseClock(parts.env.device)
            # frames/s over the iterations since the last log point (the GPU was idle at its start)
            t_collect = t_window = clock.start()
            it_window = it
            try:
                for batch in collector:
                    t_update = clock.mark()
                    metrics = {**parts.metrics(batch), **parts.learner.update(batch)}
                    it += 1
                    bar.update(1)
                    if loop.check_ranks:
                        distributed.check_same(_state_tensors(parts), what=f"after the update of iteration {it}")
                    if it % loop.log_every == 0 or it == seg_end:
                        now = clock.stop()  # waits for the GPU
                        collect_s, update_s = clock.phases(t_collect, t_update, now)
                        fps = (it - it_window) * frames_per_batch / max(now - t_window, 1e-9)
                        logged = distributed.mean_over_ranks(metrics)
                        row = _log_row(it, frames_per_batch, {"time_s": now - t_start, "collect_s": collect_s,
                                       "update_s": update_s, "frames_per_s": fps}, logged)  # fmt: skip
                        curve.append(row)
                        bar.set_postfix(reward=f"{row['reward']:.3g}", fps=f"{fps:.0f}")
                        if logger is not None:
                            logger.log_metrics({k: v for k, v in row.items() if v is not None}, step=row["frames"])
                        _refuse_divergence(logged, it, checkpoint)  # after logging the diverged row
                        if video is not None and it % loop.video_every == 0:
                            video.log(logger, step=row["frames"])
                        t_window, it_window = None, it
                    del batch  # free it before the collector writes and clones the next one
                    if it % loop.checkpoint_every == 0 and it < seg_end:  # mid-collector checkpoint
                        checkpoint = _save(parts, run, it, curve, exact=False, metrics=metrics, last=checkpoint)
                    if loop.crash_after_iteration is not None and it == loop.crash_after_iteration and crash_here:
                        os._exit(137)  # the test of resume: die like a killed process
                    if it < seg_end and budget_spent():
                        stopped = True
                        break
                    t_collect = clock.start()
                    t_window = t_collect if t_window is None else t_window
            finally:
                collector.shutdown(close_env=False)
            checkpoint = _save(parts, run, it, curve, exact=loop.exact_resume and not stopped, metrics=metrics,
                               last=checkpoint)  # fmt: skip
            if it < total and budget_spent():
                stopped = True
    finally:
        bar.close()
    if stopped and main:
        budget = " or ".join(([f"{loop.max_minutes} min"] if loop.max_minutes is not None else [])
                             + ([time.strftime("stop_by %H:%M:%S", time.localtime(loop.stop_by))]
                                if loop.stop_by is not None else []))
        print(f"[dexhier] wall-clock budget ({budget}) spent at iteration {it}/{total}; checkpoint {checkpoint}")
    return TrainResult(iterations=it, frames=it * frames_per_batch, curve=curve, checkpoint=checkpoint,
                       stopped_early=stopped)
