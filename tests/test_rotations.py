"""Property tests for dexhier.rotations against SciPy's float64 Rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dexhier import rotations as R

_component = st.floats(-1.0, 1.0, allow_nan=False, width=32)
_raw_quat = st.tuples(_component, _component, _component, _component).filter(
    lambda q: sum(c * c for c in q) > 1e-2
)
_quat_batch = st.lists(_raw_quat, min_size=1, max_size=8)
_FAST = settings(max_examples=60, deadline=None)


def _unit(batch) -> torch.Tensor:
    return R.quat_normalize(torch.tensor(batch, dtype=torch.float32))


def _scipy(q: torch.Tensor) -> Rotation:
    wxyz = q.detach().double().numpy()
    return Rotation.from_quat(wxyz[..., [1, 2, 3, 0]])  # SciPy is xyzw


def _same_rotation(a: torch.Tensor, b: torch.Tensor, atol: float) -> bool:
    # q and -q are the same rotation.
    return bool(((a - b).abs().amax(-1).le(atol) | (a + b).abs().amax(-1).le(atol)).all())


@_FAST
@given(_quat_batch, _quat_batch)
def test_product_matches_scipy_composition(qa, qb):
    n = min(len(qa), len(qb))
    a, b = _unit(qa[:n]), _unit(qb[:n])
    expected = (_scipy(a) * _scipy(b)).as_quat()[..., [3, 0, 1, 2]]
    assert _same_rotation(R.quat_multiply(a, b), torch.tensor(expected, dtype=torch.float32), 1e-5)


@_FAST
@given(_quat_batch)
def test_conjugate_is_inverse(qs):
    q = _unit(qs)
    ident = R.quat_multiply(q, R.quat_conjugate(q))
    assert torch.allclose(ident, R.quat_identity(q.shape[:-1]), atol=1e-6)


@_FAST
@given(_quat_batch, _quat_batch)
def test_distance_symmetric_in_range_and_matches_scipy(qa, qb):
    n = min(len(qa), len(qb))
    a, b = _unit(qa[:n]), _unit(qb[:n])
    d_ab, d_ba = R.quat_distance(a, b), R.quat_distance(b, a)
    assert torch.allclose(d_ab, d_ba, atol=1e-5)
    assert bool((d_ab >= 0).all()) and bool((d_ab <= math.pi + 1e-6).all())
    # Sign invariance: -b is the same rotation as b.
    assert torch.allclose(d_ab, R.quat_distance(a, -b), atol=1e-5)
    expected = (_scipy(a) * _scipy(b).inv()).magnitude()
    # The angle from atan2 is well conditioned everywhere, so float32 agrees to ~1e-5 rad.
    assert np.allclose(d_ab.double().numpy(), expected, atol=5e-5)


@_FAST
@given(_quat_batch)
def test_axis_angle_round_trip_and_scipy(qs):
    q = _unit(qs)
    rotvec = R.quat_to_axis_angle(q)
    close = np.isclose(rotvec.double().numpy(), _scipy(q).as_rotvec(), atol=1e-4).all(-1)
    # At an angle of exactly π the axis sign is ambiguous (both are the same rotation).
    at_pi = np.isclose(rotvec.norm(dim=-1).numpy(), math.pi, atol=1e-3)
    assert (close | at_pi).all()
    assert _same_rotation(R.axis_angle_to_quat(rotvec), q, 1e-5)


@_FAST
@given(_quat_batch)
def test_matrix_matches_scipy_and_round_trips(qs):
    q = _unit(qs)
    m = R.quat_to_matrix(q)
    assert np.allclose(m.double().numpy(), _scipy(q).as_matrix(), atol=1e-5)
    assert _same_rotation(R.matrix_to_quat(m), q, 1e-5)


@_FAST
@given(_quat_batch)
def test_rot6d_round_trip(qs):
    q = _unit(qs)
    x = R.quat_to_rot6d(q)
    assert x.shape == (*q.shape[:-1], 6)
    assert _same_rotation(R.rot6d_to_quat(x), q, 1e-5)
    assert torch.allclose(R.matrix_to_rot6d(R.rot6d_to_matrix(x)), x, atol=1e-5)


def test_rot6d_to_matrix_orthonormalises_arbitrary_input():
    x = torch.randn(32, 6, generator=torch.Generator().manual_seed(0))
    m = R.rot6d_to_matrix(x)
    eye = torch.eye(3).expand(32, 3, 3)
    assert torch.allclose(m.transpose(-1, -2) @ m, eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(m), torch.ones(32), atol=1e-5)


def test_quat_rotate_matches_matrix():
    g = torch.Generator().manual_seed(1)
    q = R.quat_normalize(torch.randn(10, 4, generator=g))
    v = torch.randn(10, 3, generator=g)
    expected = (R.quat_to_matrix(q) @ v.unsqueeze(-1)).squeeze(-1)
    assert torch.allclose(R.quat_rotate(q, v), expected, atol=1e-5)


def test_known_values():
    q = R.axis_angle_to_quat(torch.tensor([0.0, 0.0, math.pi / 2]))
    assert torch.allclose(q, torch.tensor([math.sqrt(0.5), 0, 0, math.sqrt(0.5)]), atol=1e-6)
    assert math.isclose(float(R.quat_distance(q, R.quat_identity(()))), math.pi / 2, rel_tol=1e-5)


@pytest.mark.parametrize("fn", [R.quat_distance, "axis_angle", "rot6d"])
def test_gradients_finite_at_identity(fn):
    q = R.quat_identity((3,)).requires_grad_(True)
    if fn == "axis_angle":
        out = R.axis_angle_to_quat(R.quat_to_axis_angle(q)).sum()
    elif fn == "rot6d":
        out = R.rot6d_to_quat(R.quat_to_rot6d(q)).sum()
    else:
        out = fn(q, R.quat_identity((3,))).sum()
    out.backward()
    assert torch.isfinite(q.grad).all()


def test_distance_gradient_matches_float64_finite_differences():
    g = torch.Generator().manual_seed(2)
    a = R.quat_normalize(torch.randn(4, 4, generator=g, dtype=torch.float64)).requires_grad_(True)
    b = R.quat_normalize(torch.randn(4, 4, generator=g, dtype=torch.float64))
    assert torch.autograd.gradcheck(lambda x: R.quat_distance(x, b), (a,))
    assert torch.autograd.gradcheck(lambda x: R.quat_to_rot6d(x), (a,))


def test_zero_quaternion_maps_to_the_identity_and_tables_survive_inference_mode():
    quat_to_matrix, quat_multiply = R.quat_to_matrix, R.quat_multiply
    # zero-filled histories (before the first frame) must read as "no rotation"
    torch.testing.assert_close(quat_to_matrix(torch.zeros(2, 4)), torch.eye(3).expand(2, 3, 3))
    with torch.inference_mode():  # first use here must not cache inference tensors ...
        quat_to_matrix(torch.randn(3, 4, dtype=torch.float16))
        quat_multiply(torch.randn(3, 4, dtype=torch.float16), torch.randn(3, 4, dtype=torch.float16))
    q = torch.randn(5, 4, dtype=torch.float16, requires_grad=True)  # ... that autograd then needs
    (quat_to_matrix(q).sum() + quat_multiply(q, q).sum()).backward()
    assert torch.isfinite(q.grad).all()
