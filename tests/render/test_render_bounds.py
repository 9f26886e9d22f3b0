"""Screen bounds of the depth renderer: they hold everything they bound, and are tight."""

from __future__ import annotations

import numpy as np
import warp as wp

from dexhier.render.geometry import (
    PRIM_BOX,
    PRIM_CAPSULE,
    box_pixel_rect,
    camera_half_extents,
    cap_pixel_rect,
    clipped_cap_pixel_rect,
)

W = H = 64
INTR = np.array([60.0, 60.0, 32.0, 32.0], dtype=np.float32)  # fx, fy, cx, cy


@wp.kernel
def _rects(c: wp.array[wp.vec3], n: wp.array[wp.vec3], r: wp.array[float], sag: wp.array[float],
           intr: wp.vec4, tight: wp.array[wp.vec4i], loose: wp.array[wp.vec4i]):
    k = wp.tid()
    tight[k] = cap_pixel_rect(c[k], n[k], r[k], sag[k], intr, W, H)
    loose[k] = box_pixel_rect(c[k], wp.vec3(r[k], r[k], r[k]), intr, W, H)  # bounding sphere


def _hit_pixels(c, n, r, rad, clips=()) -> set[tuple[int, int]]:
    """Pixel centres whose camera ray meets the disk (rad = 0) or cap (sphere of radius rad),
    kept by the clip lines ``clips`` ((m, delta) pairs)."""
    i, j = np.meshgrid(np.arange(W), np.arange(H), indexing="xy")
    d = np.stack([(i + 0.5 - INTR[2]) / INTR[0], -(j + 0.5 - INTR[3]) / INTR[1], -np.ones_like(i, float)], -1)
    if rad > 0:
        s = c - rad * n
        a, b = (d * d).sum(-1), d @ s
        disc = b * b - a * (s @ s - rad * rad)
        t = np.where(disc >= 0, (b - np.sqrt(np.maximum(disc, 0))) / a, np.inf)
    else:
        den = d @ n
        t = np.where(den < 0, (n @ c) / np.where(den < 0, den, -1.0), np.inf)
    q = t[..., None] * d - c
    hit = np.isfinite(t) & ((q * q).sum(-1) <= r * r)
    with np.errstate(invalid="ignore"):  # rays that miss have q = inf
        for m, delta in clips:
            hit &= q @ m <= delta
    return set(zip(i[hit].tolist(), j[hit].tolist(), strict=True))


def _random_surfels(rng, num: int, *, half_width: float, radius: tuple[float, float], cap_share: float,
                    cap_radius: tuple[float, float]):
    """``num`` random front-facing surfels 0.2–0.4 m in front of the camera: centres, normals,
    radii, cap radii (0 for a flat disc; ``cap_share`` of them curved) and the caps' sag."""
    c = np.stack([rng.uniform(-half_width, half_width, num), rng.uniform(-half_width, half_width, num),
                  -rng.uniform(0.2, 0.4, num)], -1)  # fmt: skip
    n = rng.normal(size=(num, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(((n * c).sum(1) > 0)[:, None], -n, n)  # front-facing, as the kernel keeps them
    r = rng.uniform(*radius, num)
    rad = np.where(rng.random(num) < cap_share, rng.uniform(*cap_radius, num), 0.0)
    sag = np.where(rad > 0, np.where(r > rad, r, rad - np.sqrt(np.maximum(rad**2 - r**2, 0))), 0.0)
    return c, n, r, rad, sag


def test_surfel_rect_holds_every_hit_and_is_tighter_than_the_sphere():
    rng = np.random.default_rng(0)
    num = 400
    c, n, r, rad, sag = _random_surfels(rng, num, half_width=0.08, radius=(0.002, 0.008), cap_share=0.7,
                                        cap_radius=(0.004, 0.05))  # fmt: skip
    arrays = [wp.array(x.astype(np.float32), dtype=dt) for x, dt in
              ((c, wp.vec3), (n, wp.vec3), (r, float), (sag, float))]  # fmt: skip
    tight, loose = wp.zeros(num, dtype=wp.vec4i), wp.zeros(num, dtype=wp.vec4i)
    wp.launch(_rects, dim=num, inputs=[*arrays, wp.vec4(*INTR), tight, loose])
    tight, loose = tight.numpy(), loose.numpy()
    hits = 0
    for k in range(num):
        i0, j0, i1, j1 = tight[k]
        for i, j in _hit_pixels(c[k], n[k], r[k], rad[k]):
            hits += 1
            assert i0 <= i <= i1 and j0 <= j <= j1, (k, (i, j), tight[k])
    area = lambda x: np.maximum(x[:, 2] - x[:, 0] + 1, 0) * np.maximum(x[:, 3] - x[:, 1] + 1, 0)  # noqa: E731
    assert hits > num  # the surfels do cover pixels
    assert area(tight).sum() < 0.85 * area(loose).sum()


@wp.kernel
def _extents(prim: int, size: wp.vec3, rot: wp.array[wp.mat33], out: wp.array[wp.vec3]):
    k = wp.tid()
    out[k] = camera_half_extents(prim, size, rot[k])


def _random_rotations(rng, num: int) -> np.ndarray:
    q = rng.normal(size=(num, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], -1).reshape(num, 3, 3)  # fmt: skip


def test_occluder_boxes_hold_the_primitive_and_beat_its_sphere():
    rng = np.random.default_rng(1)
    rot = _random_rotations(rng, 200)
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T  # 8 corners
    cases = {
        PRIM_BOX: (np.array([0.0098, 0.01375, 0.027]), lambda s: signs * s),
        # the capsule's segment end points, padded by its radius below
        PRIM_CAPSULE: (np.array([0.012, 0.02, 0.0]), lambda s: np.array([[0, 0, s[1]], [0, 0, -s[1]]])),
    }
    for prim, (size, points) in cases.items():
        out = wp.zeros(len(rot), dtype=wp.vec3)
        wp.launch(_extents, dim=len(rot), inputs=[prim, wp.vec3(*size), wp.array(rot.astype(np.float32), dtype=wp.mat33), out])
        ext = out.numpy()
        reach = np.abs(np.einsum("nij,pj->npi", rot, points(size))).max(1)  # [n, 3]
        if prim == PRIM_CAPSULE:
            reach = reach + size[0]
        np.testing.assert_allclose(ext, reach, rtol=1e-5, atol=1e-7)  # exact, so also tight
        sphere = np.linalg.norm(size) if prim == PRIM_BOX else size[0] + size[1]
        # screen area scales with the x-y cross-section: the box's against the sphere's
        assert (ext[:, 0] * ext[:, 1]).mean() < 0.75 * sphere**2


@wp.kernel
def _clipped_rects(c: wp.array[wp.vec3], n: wp.array[wp.vec3], r: wp.array[float], sag: wp.array[float],
                   clip0: wp.array[wp.vec4], clip1: wp.array[wp.vec4], intr: wp.vec4, tight: wp.array[wp.vec4i],
                   whole: wp.array[wp.vec4i]):
    k = wp.tid()
    tight[k] = clipped_cap_pixel_rect(c[k], n[k], r[k], sag[k], clip0[k], clip1[k], intr, W, H)
    whole[k] = cap_pixel_rect(c[k], n[k], r[k], sag[k], intr, W, H)


def test_clipped_surfel_rect_holds_every_kept_hit_and_is_tighter():
    rng = np.random.default_rng(2)
    num = 400
    c, n, r, rad, sag = _random_surfels(rng, num, half_width=0.06, radius=(0.003, 0.01), cap_share=0.5,
                                        cap_radius=(0.01, 0.05))  # fmt: skip
    clips = np.zeros((num, 2, 4))
    clips[:, :, 3] = 1.0e6
    for slot, share in ((0, 0.9), (1, 0.4)):  # most surfels cut once, some twice, a few never
        cut = rng.random(num) < share
        m = np.cross(n, rng.normal(size=(num, 3)))  # a direction in the tangent plane
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        clips[cut, slot, :3] = m[cut]
        clips[cut, slot, 3] = rng.uniform(-0.5, 1.2, num)[cut] * r[cut]
    arrays = [wp.array(x.astype(np.float32), dtype=dt) for x, dt in
              ((c, wp.vec3), (n, wp.vec3), (r, float), (sag, float), (clips[:, 0], wp.vec4), (clips[:, 1], wp.vec4))]  # fmt: skip
    tight, whole = wp.zeros(num, dtype=wp.vec4i), wp.zeros(num, dtype=wp.vec4i)
    wp.launch(_clipped_rects, dim=num, inputs=[*arrays, wp.vec4(*INTR), tight, whole])
    tight, whole = tight.numpy(), whole.numpy()
    hits = 0
    for k in range(num):
        i0, j0, i1, j1 = tight[k]
        lines = [(clips[k, s, :3], clips[k, s, 3]) for s in range(2)]
        for i, j in _hit_pixels(c[k], n[k], r[k], rad[k], lines):
            hits += 1
            assert i0 <= i <= i1 and j0 <= j <= j1, (k, (i, j), tight[k])
    area = lambda x: np.maximum(x[:, 2] - x[:, 0] + 1, 0) * np.maximum(x[:, 3] - x[:, 1] + 1, 0)  # noqa: E731
    assert hits > num
    assert (area(tight) <= area(whole)).all()
    assert area(tight).sum() < 0.8 * area(whole).sum()
