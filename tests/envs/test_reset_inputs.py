"""Reset inputs reach the env through a ``TransformedEnv``: the commanded rotation axis.

TorchRL's ``TransformedEnv._reset`` forwards only the reset and ``state_spec`` keys to its base
env; these tests pin that ``commanded_axis_id`` is one of them, through the stages' stack and
through a plain user-built stack, on full, partial and auto-resets, and that an axis the env
cannot honour raises instead of being replaced by a draw.
"""

from __future__ import annotations

import warnings

import pytest
import torch
from torchrl.envs import Compose, RewardSum, StepCounter, Transform, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from dexhier.envs import RotationConfig, RotationEnv, SceneConfig
from dexhier.envs.rotation import COMMANDED_AXIS, DRAW
from dexhier.training.env_stack import EnvStackConfig, make_env_stack

N = 4
SCENE = SceneConfig(objects=("tennis_ball", "cylinder_square"))
FIRST, SECOND = torch.tensor([0, 3, 4, 5]), torch.tensor([2, 1, 0, 3])
STACKS = ("stack", "plain")


@pytest.fixture(scope="module")
def base_env() -> RotationEnv:
    return RotationEnv(RotationConfig(num_worlds=N, scene=SCENE))


@pytest.fixture(scope="module")
def stacks(base_env) -> dict:
    """The stages' stack and a plain user-built one, over one env (each test resets it)."""
    return {"stack": make_env_stack(base_env, EnvStackConfig()),
            "plain": TransformedEnv(base_env, Compose(StepCounter(), RewardSum()))}


def _command(env, axes: torch.Tensor, td=None, mask=None):
    td = env.reset() if td is None else td
    td = td.set(COMMANDED_AXIS, axes.clone())
    if mask is not None:
        td = td.set("_reset", mask[:, None])
    return env.reset(td)


def _steps(env, td, n: int):
    """``n`` zero-action steps without auto-reset; yields each step's next observations."""
    for _ in range(n):
        td = env.step(td.set("action", torch.zeros(N, 16)))
        yield td["next"]
        td = step_mdp(td)


@pytest.mark.parametrize("name", STACKS)
def test_specs_hold_the_commanded_axis_as_state(stacks, name):
    env = stacks[name]
    assert COMMANDED_AXIS in env.state_spec.keys()
    check_env_specs(env)


@pytest.mark.parametrize("name", STACKS)
def test_full_reset_takes_the_commanded_axes_for_the_episode(stacks, name):
    env = stacks[name]
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)  # no set_state opt-in: no TorchRL warning
        td = _command(env, FIRST)
    assert torch.equal(td["rot_axis_id"], FIRST)
    assert (td[COMMANDED_AXIS] == DRAW).all()  # a command is spent by its reset
    for nxt in _steps(env, td, 3):
        assert torch.equal(nxt["rot_axis_id"], FIRST)


@pytest.mark.parametrize("name", STACKS)
def test_partial_reset_takes_the_commands_of_the_reset_worlds_only(stacks, name):
    env = stacks[name]
    td = _command(env, FIRST)
    td = next(_steps(env, td, 1)).clone()
    mask = torch.tensor([True, False, False, True])
    td = _command(env, SECOND, td=td, mask=mask)
    expected = torch.where(mask, SECOND, FIRST)
    assert torch.equal(td["rot_axis_id"], expected)
    for nxt in _steps(env, td, 2):
        assert torch.equal(nxt["rot_axis_id"], expected)


@pytest.mark.parametrize("name,always_reset", [("stack", True), ("stack", False), ("plain", None)])
def test_auto_reset_never_reuses_a_carried_command(stacks, name, always_reset):
    """A command left in the data does not pin the next episode: the auto-reset draws."""
    env = stacks[name]
    if always_reset is not None:
        env.always_reset = always_reset
    done = torch.tensor([True, False, True, False])
    td = _command(env, torch.zeros(N, dtype=torch.long))
    seen = set()
    try:
        for _ in range(8):
            td = td.set(COMMANDED_AXIS, torch.zeros(N, dtype=torch.long)).set("done", done[:, None].clone())
            td = env.maybe_reset(td)
            assert (td["rot_axis_id"][~done] == 0).all()  # worlds not reset keep their axis
            assert (td[COMMANDED_AXIS][done] == DRAW).all()
            seen |= set(td["rot_axis_id"][done].tolist())
    finally:
        if always_reset is not None:
            env.always_reset = None
    assert len(seen) > 1


@pytest.mark.parametrize("name", STACKS)
@pytest.mark.parametrize("axes,match", [
    (torch.tensor([0, 1, 6, 2]), "cannot be honoured"),
    (torch.tensor([0, -2, 1, 2]), "cannot be honoured"),
    (torch.tensor([0.0, 1.0, 2.0, 3.0]), "long tensor"),
    (torch.tensor([0, 1, 2, 3], dtype=torch.int32), "long tensor"),
    (torch.zeros(N, 1, dtype=torch.long), "shape"),
])
def test_a_bad_axis_raises(stacks, name, axes, match):
    with pytest.raises(ValueError, match=match):
        _command(stacks[name], axes)


def test_an_axis_outside_restricted_axes_raises():
    env = make_env_stack(RotationEnv(RotationConfig(num_worlds=N, scene=SCENE, axes=(0, 1))), EnvStackConfig())
    with pytest.raises(ValueError, match=r"axis ids \[0, 1\]"):
        _command(env, torch.tensor([0, 1, 4, 0]))
    td = _command(env, torch.tensor([1, 0, DRAW, DRAW]))
    assert td["rot_axis_id"][:2].tolist() == [1, 0] and set(td["rot_axis_id"][2:].tolist()) <= {0, 1}


class _DropCommand(Transform):
    def transform_state_spec(self, state_spec):
        del state_spec[COMMANDED_AXIS]
        return state_spec


def test_the_stack_refuses_a_transform_that_drops_a_reset_input(base_env):
    with pytest.raises(ValueError, match=COMMANDED_AXIS):
        make_env_stack(base_env, EnvStackConfig(), extra=[_DropCommand()])
