"""Auto-reset without host reads (``SyncFreeAutoReset`` on the bare env, ``SyncFreeResetEnv``
on the stages' stack): the same data as TorchRL's ``step_and_maybe_reset``, and no tensor value
read back in the reset path."""

from __future__ import annotations

import traceback

import pytest
import torch
from torch.overrides import TorchFunctionMode

from dexhier.envs import RotationConfig, RotationEnv, SceneConfig
from dexhier.modules.recurrent import make_window_primer
from dexhier.training.env_stack import EnvStackConfig, make_env_stack

WORLDS, STEPS = 6, 10


def _env(kind: str, always_reset: bool):
    """The bare RotationEnv or the stages' stack over it, with 3-step episodes."""
    cfg = RotationConfig(num_worlds=WORLDS, episode_length=3, scene=SceneConfig(objects=("tennis_ball",)), seed=4)
    env = RotationEnv(cfg)
    if kind == "stack":
        primer = make_window_primer({("history", "w"): (4, 2), ("history", "k"): (3,)},
                                    dtypes={("history", "k"): torch.int64})  # fmt: skip
        env = make_env_stack(env, EnvStackConfig(joint_history=3, object_history=2, blank_depth=(8, 8)),
                             extra=[primer])  # fmt: skip
    env.always_reset = always_reset
    return env


def _gen(env) -> torch.Generator:
    return getattr(env, "base_env", env)._gen


def _assert_same(a, b, where: str, skip=()) -> None:
    keys_a, keys_b = set(a.keys(True, True)), set(b.keys(True, True))
    assert keys_a == keys_b, (where, keys_a ^ keys_b)
    for key in keys_a - set(skip):
        torch.testing.assert_close(a.get(key), b.get(key), msg=lambda m, key=key: f"{where} {key}: {m}")


def _level(torchrl_env, ours) -> None:
    # a reset of no world still draws the env's per-world noise: keep the two streams level
    _gen(ours).set_state(_gen(torchrl_env).get_state())


def _one_step(env):
    td = env.reset()
    td["action"] = torch.zeros(WORLDS, 16)
    return env.step_and_maybe_reset(td)[1]


@pytest.mark.parametrize("kind", ["bare", "stack"])
def test_always_reset_gives_torchrls_auto_reset_data(kind):
    torchrl_env, ours = _env(kind, False), _env(kind, True)
    roots = [_one_step(torchrl_env), _one_step(ours)]
    _level(torchrl_env, ours)
    half = (torch.arange(WORLDS) < WORLDS // 2).unsqueeze(-1)  # restarted: their episodes end a step later
    td_a, td_b = (env.reset(td.set("_reset", half.clone())) for env, td in zip((torchrl_env, ours), roots, strict=True))
    _assert_same(td_a, td_b, "start")
    gen = torch.Generator().manual_seed(0)
    resets = []
    for step in range(STEPS):
        action = torch.rand(WORLDS, 16, generator=gen) * 2 - 1
        td_a["action"], td_b["action"] = action, action.clone()
        data_a, td_a = torchrl_env.step_and_maybe_reset(td_a)
        data_b, td_b = ours.step_and_maybe_reset(td_b)
        _assert_same(data_a, data_b, f"step {step} data")
        # the finished step's action, which the policy replaces: TorchRL zeroes it in reset rows
        # of a partial reset only; here it stays
        _assert_same(td_a, td_b, f"step {step} next root", skip=("action",))
        resets.append(int(data_a["next", "done"].sum()))
        _level(torchrl_env, ours)
    # steps with no, some and all worlds resetting were compared
    assert 0 in resets and WORLDS // 2 in resets, resets


class HostReads(TorchFunctionMode):
    """Records reads of tensor values on the host (each a device sync on CUDA), except inside
    the env's two captured functions (on CUDA they replay as graphs, not as Python)."""

    READS = {torch.Tensor.__bool__, torch.Tensor.item, torch.Tensor.tolist, torch.Tensor.__int__,
             torch.Tensor.__float__, torch.Tensor.__index__, torch.Tensor.nonzero, torch.nonzero,
             torch.Tensor.cpu, torch.Tensor.numpy, torch.Tensor.masked_select, torch.masked_select}  # fmt: skip
    CAPTURED = {"_reset_masked", "_control_step"}

    def __init__(self) -> None:
        super().__init__()
        self.sites: list[str] = []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        index = args[1] if func in (torch.Tensor.__getitem__, torch.Tensor.__setitem__) else None
        masked = torch.is_tensor(index) and index.dtype == torch.bool
        if func in self.READS or masked:
            stack = traceback.extract_stack()[:-1]
            if not any(f.name in self.CAPTURED and "/dexhier/envs/" in f.filename for f in stack):
                self.sites.append(f"{stack[-1].filename}:{stack[-1].lineno} {getattr(func, '__name__', func)}")
        return func(*args, **kwargs)


@pytest.mark.parametrize("kind", ["bare", "stack"])
def test_the_reset_path_reads_nothing_back(kind):
    torchrl_env, ours = _env(kind, False), _env(kind, True)
    roots = []
    half = (torch.arange(WORLDS) < WORLDS // 2).unsqueeze(-1)
    for env in (torchrl_env, ours):
        td = env.reset(_one_step(env).set("_reset", half.clone()))  # half the worlds a step behind
        td["action"] = torch.zeros(WORLDS, 16)
        _, td = env.step_and_maybe_reset(td)
        td["action"] = torch.zeros(WORLDS, 16)
        roots.append(env._step_mdp(env.step(td)))  # the other half ends its episode here
    assert int(roots[0]["done"].sum()) == WORLDS // 2  # a partial reset is due
    with HostReads() as torchrl_reads:
        torchrl_env.maybe_reset(roots[0])
    with HostReads() as our_reads:
        ours.maybe_reset(roots[1])
    assert len(torchrl_reads.sites) >= 3, "the detector should see TorchRL's own reads"
    assert not our_reads.sites, our_reads.sites
    assert not bool(roots[1]["done"].any())
    if kind == "stack":
        assert bool(roots[1]["is_init"][WORLDS // 2:].all())
