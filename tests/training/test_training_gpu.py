"""CUDA-only checks of the training code: the stack's auto-reset and the phase clock (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch

from dexhier.envs import RotationConfig, RotationEnv, SceneConfig

pytestmark = pytest.mark.gpu

SCENE = SceneConfig(objects=("tennis_ball", "cylinder_square"))


def test_stack_auto_reset_never_waits_for_the_gpu():
    """On CUDA the env stack's auto-reset (SyncFreeResetEnv, with the stages' primers and blank
    depth) runs under sync-debug "error" through partial resets; TorchRL's own maybe_reset
    would raise there."""
    from dexhier.modules.recurrent import make_window_primer
    from dexhier.training.env_stack import EnvStackConfig, make_env_stack

    cfg = RotationConfig(num_worlds=64, device="cuda", grasp_cache=None, scene=SCENE, episode_length=3)
    primer = make_window_primer({("history", "w"): (4, 2), ("history", "k"): (3,)},
                                dtypes={("history", "k"): torch.int64})  # fmt: skip
    env = make_env_stack(RotationEnv(cfg), EnvStackConfig(joint_history=3, object_history=2, blank_depth=(8, 8)),
                         extra=[primer])  # fmt: skip
    td = env.reset()
    for _ in range(4):  # warm-up through a full reset
        td["action"] = torch.zeros(64, 16, device="cuda")
        _, td = env.step_and_maybe_reset(td)
    td = env.reset(td.set("_reset", (torch.arange(64, device="cuda") < 32).unsqueeze(-1)))
    partial = 0
    for _ in range(3):  # the two halves end their episodes at different steps
        td["action"] = torch.zeros(64, 16, device="cuda")
        root = env._step_mdp(env.step(td))
        partial += int(0 < int(root["done"].sum()) < 64)  # read before the merge rewrites it
        torch.cuda.synchronize()
        torch.cuda.set_sync_debug_mode("error")
        try:
            td = env.maybe_reset(root)
        finally:
            torch.cuda.set_sync_debug_mode("default")
    assert partial >= 1 and not bool(td["done"].any())


def test_phase_clock_books_the_collections_gpu_tail_to_the_collection():
    """The trainer's collect/update split follows the GPU: work queued before the batch-ready
    mark counts as collection even though the host reached the mark at once."""
    import time

    from dexhier.training.phase_clock import PhaseClock

    x = torch.randn(4096, 4096, device="cuda")
    torch.tanh(x @ x)  # warm-up: cuBLAS set-up and kernel loading stay out of the timed window
    torch.cuda.synchronize()
    clock = PhaseClock(torch.device("cuda"))
    t0 = clock.start()
    for _ in range(50):  # "collection": queued, not waited for
        x = torch.tanh(x @ x)
    t1 = clock.mark()
    time.sleep(0.01)  # "update": host-only
    now = clock.stop()
    collect_s, update_s = clock.phases(t0, t1, now)
    assert t1 - t0 < 0.5 * collect_s  # the host got past the collection long before the GPU
    assert collect_s + update_s == pytest.approx(now - t0, rel=0.2, abs=2e-3)
