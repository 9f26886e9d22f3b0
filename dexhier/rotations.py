"""Batched, differentiable rotation maths in MuJoCo's quaternion order (w, x, y, z).

Every function accepts any number of leading batch dimensions: quaternions are ``[..., 4]``,
rotation vectors ``[..., 3]``, matrices ``[..., 3, 3]`` and the 6-D representation of Zhou et
al. ("On the Continuity of Rotation Representations in Neural Networks", 2019) ``[..., 6]``,
laid out as the first two *columns* of the rotation matrix, ``[c0 (3), c1 (3)]``.

Example:
    >>> import math, torch
    >>> q = axis_angle_to_quat(torch.tensor([0.0, 0.0, math.pi / 2]))
    >>> round(float(quat_distance(q, quat_identity(()))), 4)
    1.5708
    >>> torch.allclose(rot6d_to_quat(quat_to_rot6d(q)), q, atol=1e-6)
    True
"""

from __future__ import annotations

import functools

import torch

__all__ = [
    "axis_angle_to_quat",
    "matrix_to_quat",
    "matrix_to_rot6d",
    "quat_conjugate",
    "quat_distance",
    "quat_identity",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_axis_angle",
    "quat_to_matrix",
    "quat_to_rot6d",
    "rot6d_to_matrix",
    "rot6d_to_quat",
]

# Product tables (index of the first factor, of the second, sign), 4 terms per output entry.
# Hamilton product a ⊗ b, components (w, x, y, z):
_MUL_TABLE = (
    (0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1),
    (0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1),
    (0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1),
    (0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1),
)  # fmt: skip
# Rotation matrix of a unit (w, x, y, z), row-major, minus the identity: every entry is two
# products (R00 = 1 - 2y² - 2z², R01 = 2xy - 2wz, ...); a zero quaternion gives the identity.
_MAT_TABLE = (
    (2, 2, -2), (3, 3, -2),  # R00
    (1, 2, 2), (0, 3, -2),  # R01
    (1, 3, 2), (0, 2, 2),  # R02
    (1, 2, 2), (0, 3, 2),  # R10
    (1, 1, -2), (3, 3, -2),  # R11
    (2, 3, 2), (0, 1, -2),  # R12
    (1, 3, 2), (0, 2, -2),  # R20
    (2, 3, 2), (0, 1, 2),  # R21
    (1, 1, -2), (2, 2, -2),  # R22
)  # fmt: skip


@functools.cache
def _table(table: tuple, device: torch.device, dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
    # Built once per device and dtype: indexing with Python lists would copy them to the
    # device at every call. Never inference tensors, which autograd could not save later.
    with torch.inference_mode(False):
        t = torch.tensor(table)
        return t[:, 0].to(device), t[:, 1].to(device), t[:, 2].to(device=device, dtype=dtype)


@functools.cache
def _eye3(device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    with torch.inference_mode(False):
        return torch.eye(3, device=device, dtype=dtype)


# Below this norm a vector part is treated as zero and a Taylor expansion is used, so that
# functions stay finite and differentiable at the identity.
_SMALL = 1e-6


def quat_identity(batch_shape: tuple[int, ...] | torch.Size, **tensor_kwargs) -> torch.Tensor:
    """The identity rotation ``(1, 0, 0, 0)`` with shape ``[*batch_shape, 4]``."""
    q = torch.zeros(*batch_shape, 4, **tensor_kwargs)
    q[..., 0] = 1.0
    return q


def quat_normalize(q: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Scale ``q`` to unit norm (a zero quaternion stays finite: it is divided by ``eps``)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    """The conjugate ``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``); broadcasts batch dims."""
    # Each output component is a signed sum of four products a_i b_j: gather them and sum, a
    # handful of kernels instead of ~28 (these run in every planner forward and PPO loss).
    ia, ib, sign = _table(_MUL_TABLE, a.device, a.dtype)
    a, b = torch.broadcast_tensors(a, b)
    terms = a[..., ia] * b[..., ib] * sign
    return terms.unflatten(-1, (4, 4)).sum(-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v [..., 3]`` by unit quaternions ``q [..., 4]``."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


def _safe_norm(v: torch.Tensor) -> torch.Tensor:
    # The plain norm has an undefined gradient at zero; clamping the squared norm keeps the
    # gradient finite (and zero) there.
    return (v * v).sum(-1).clamp_min(_SMALL**2).sqrt()


def quat_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Geodesic angle in radians, in ``[0, π]``, between the rotations ``a`` and ``b``.

    Symmetric and blind to the sign of either quaternion (``q`` and ``-q`` are one rotation).
    Inputs need not be exactly unit: the relative rotation is normalised first.
    """
    rel = quat_normalize(quat_multiply(a, quat_conjugate(b)))
    return 2.0 * torch.atan2(_safe_norm(rel[..., 1:]), rel[..., 0].abs())


def quat_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    """Rotation vector (unit axis × angle, angle in ``[0, π]``) of the unit quaternion ``q``."""
    q = quat_normalize(q)
    # q and -q are the same rotation; choosing w >= 0 keeps the angle in [0, π].
    q = torch.where(q[..., :1] < 0, -q, q)
    w, v = q[..., :1], q[..., 1:]
    sin_half = _safe_norm(v).unsqueeze(-1)
    angle = 2.0 * torch.atan2(sin_half, w)
    # angle / sin(angle / 2) → 2 / w as the angle → 0 (w ≈ 1 there).
    scale = torch.where(sin_half > _SMALL, angle / sin_half, 2.0 / w.clamp_min(_SMALL))
    return v * scale


def axis_angle_to_quat(rotvec: torch.Tensor) -> torch.Tensor:
    """Unit quaternion of the rotation vector ``rotvec`` (axis × angle in radians)."""
    angle = _safe_norm(rotvec).unsqueeze(-1)
    half = 0.5 * angle
    # sin(θ/2)/θ → 1/2 − θ²/48 as θ → 0.
    sinc_half = torch.where(angle > 1e-4, torch.sin(half) / angle, 0.5 - angle * angle / 48.0)
    return torch.cat([torch.cos(half), rotvec * sinc_half], dim=-1)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``[..., 3, 3]`` of ``q`` (normalised first)."""
    # Every entry is the identity's plus two signed products q_i q_j of the unit quaternion:
    # one gather-multiply-sum instead of ~45 kernels.
    i, j, sign = _table(_MAT_TABLE, q.device, q.dtype)
    q = quat_normalize(q)
    terms = q[..., i] * q[..., j] * sign
    return terms.unflatten(-1, (3, 3, 2)).sum(-1) + _eye3(q.device, terms.dtype)


def matrix_to_quat(m: torch.Tensor) -> torch.Tensor:
    """Unit quaternion (sign chosen with ``w >= 0``) of the rotation matrix ``m [..., 3, 3]``.

    Builds the four candidate solutions, each divided by one of ``4w, 4x, 4y, 4z``, and keeps
    the one with the largest divisor, so no branch divides by a small number.
    """
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # 4·(w², x², y², z²) from the diagonal.
    squares4 = torch.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        dim=-1,
    )
    two_abs = squares4.clamp_min(_SMALL).sqrt()  # 2·|component|
    sym = [m21 - m12, m02 - m20, m10 - m01, m10 + m01, m02 + m20, m21 + m12]
    d_wx, d_wy, d_wz, s_xy, s_xz, s_yz = sym
    # Row k holds 4·c_k·(w, x, y, z) for the candidate whose k-th component is the divisor.
    numerators = torch.stack(
        [
            torch.stack([squares4[..., 0], d_wx, d_wy, d_wz], dim=-1),
            torch.stack([d_wx, squares4[..., 1], s_xy, s_xz], dim=-1),
            torch.stack([d_wy, s_xy, squares4[..., 2], s_yz], dim=-1),
            torch.stack([d_wz, s_xz, s_yz, squares4[..., 3]], dim=-1),
        ],
        dim=-2,
    )
    candidates = numerators / (2.0 * two_abs.unsqueeze(-1))
    best = squares4.argmax(dim=-1, keepdim=True)
    q = candidates.gather(-2, best.unsqueeze(-1).expand(*best.shape[:-1], 1, 4)).squeeze(-2)
    q = quat_normalize(q)
    return torch.where(q[..., :1] < 0, -q, q)


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    """The 6-D representation: the first two columns of ``m``, concatenated ``[c0, c1]``."""
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """Rotation matrix from any (non-degenerate) 6-D vector, by Gram–Schmidt.

    The network output need not be orthonormal: the first column is normalised, the second is
    made orthogonal to it and normalised, the third is their cross product.
    """
    a, b = x[..., :3], x[..., 3:]
    c0 = a / _safe_norm(a).unsqueeze(-1)
    b = b - (c0 * b).sum(-1, keepdim=True) * c0
    c1 = b / _safe_norm(b).unsqueeze(-1)
    c2 = torch.linalg.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


def quat_to_rot6d(q: torch.Tensor) -> torch.Tensor:
    """6-D representation ``[..., 6]`` of the quaternion ``q`` (sign-invariant, continuous)."""
    return matrix_to_rot6d(quat_to_matrix(q))


def rot6d_to_quat(x: torch.Tensor) -> torch.Tensor:
    """Unit quaternion (``w >= 0``) of a 6-D representation."""
    return matrix_to_quat(rot6d_to_matrix(x))
