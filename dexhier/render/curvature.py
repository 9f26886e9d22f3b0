"""Per-sample convex curvature, so surfels on curved surfaces follow the surface.

A flat disk tangent to a sphere of radius R pokes out of it by up to r^2 / (2R) at its rim; at
the silhouette that grows the object's outline. Giving each surfel the shape of a spherical cap
of the sample's largest convex curvature keeps it on (or just inside) the surface.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["NEIGHBOUR_REACH", "convex_curvature"]

NEIGHBOUR_REACH = 2.5  # spacings within which neighbours set a sample's curvature


def convex_curvature(
    points: np.ndarray, normals: np.ndarray, spacing: float, *, smooth_deg: float = 25.0
) -> np.ndarray:
    """Largest convex normal curvature (1/m) per sample, float32 [P]; 0 on flat/concave parts.

    Estimated from neighbours within ``NEIGHBOUR_REACH`` spacings whose normals differ by less than
    ``smooth_deg`` (so sharp edges, handled by clip lines, do not count):
    k_ij = (n_i - n_j) . (p_i - p_j) / |p_i - p_j|^2, positive where the surface is convex.
    """
    pts = points.astype(np.float64)
    nrm = normals.astype(np.float64)
    tree = cKDTree(pts)
    pairs = tree.query_pairs(NEIGHBOUR_REACH * spacing, output_type="ndarray")
    k = np.zeros(pts.shape[0])
    if pairs.size == 0:
        return k.astype(np.float32)
    i, j = pairs[:, 0], pairs[:, 1]
    dp = pts[i] - pts[j]
    dn = nrm[i] - nrm[j]
    smooth = (nrm[i] * nrm[j]).sum(-1) > np.cos(np.radians(smooth_deg))
    kij = np.where(smooth, (dn * dp).sum(-1) / np.maximum((dp * dp).sum(-1), 1e-18), 0.0)
    np.maximum.at(k, i, kij)
    np.maximum.at(k, j, kij)
    return np.maximum(k, 0.0).astype(np.float32)
