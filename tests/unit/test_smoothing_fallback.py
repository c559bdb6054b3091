"""scni face points on warped boundary facets: the facet-interpolation fallback
(spg.integration.smoothing.facet_fallback) where the GMF facet evaluation has no solution."""
import numpy as np
import pytest

import spg
from spg.core.errors import ShapeFunctionError
from spg.integration.smoothing import facet_fallback


def _warped_cloud():
    # A jittered hex cube whose boundary particles are moved off their planes (0.03 h-ish random)
    # and then turned 0.3 rad about z: measured 2 boundary face points where no neighbour is in
    # the facet plane and GMF fails (no rotation or smaller warps: none).
    c = spg.ParticleCloud.grid([0.0] * 3, [1.0] * 3, (4, 4, 4), jitter=0.2, seed=3, cell="hex")
    b = np.asarray(c.boundary_particles)
    X = c.X.copy()
    X[b] += 0.03 * np.random.default_rng(0).standard_normal((b.size, 3))
    t = 0.3
    R = np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0.0, 0.0, 1.0]])
    return spg.ParticleCloud.from_arrays(X @ R.T, c.cells, c.cell_type)


def _face_values(disc, tolerate):
    g = disc.smoothing_geometry
    xq, nda, b = g["xq"], g["nda"], g["boundary"]
    nrm = np.zeros_like(xq)
    nrm[b] = nda[b] / np.linalg.norm(nda[b], axis=1)[:, None]
    tol = None
    if tolerate:
        tol = np.zeros(xq.shape[0], dtype=bool)
        tol[g["facet_point"]] = True
    return disc.evaluate(xq, gradients=False, normals=nrm, tolerate=tol)


def test_fallback_only_where_gmf_fails_and_linear_exact():
    cloud = _warped_cloud()
    disc = spg.Discretization(cloud, spg.Options(integration="scni"))
    g = disc.smoothing_geometry
    with pytest.raises(ShapeFunctionError):
        _face_values(disc, tolerate=False)
    sf = _face_values(disc, tolerate=True)
    failed = np.flatnonzero(sf.status != 0)
    assert failed.size > 0 and np.all(g["boundary"][failed])
    new, n = facet_fallback(sf, g)
    assert n == failed.size
    A, B = sf.matrix().toarray(), new.matrix().toarray()
    ok = np.ones(A.shape[0], dtype=bool)
    ok[failed] = False
    assert np.array_equal(A[ok], B[ok])  # rows where GMF succeeded: bit for bit
    # replaced rows: a partition of unity on the facet's vertices that reproduces the point
    xq = g["xq"][failed]
    assert np.all(B[failed] >= 0.0)
    assert np.abs(B[failed].sum(axis=1) - 1.0).max() < 1e-14
    assert np.abs(B[failed] @ cloud.X - xq).max() < 1e-14
    for r, p in enumerate(failed):
        k = int(np.flatnonzero(g["facet_point"] == p)[0])
        verts = g["facet_vertices"][k][g["facet_weights"][k] != 0]
        assert set(np.flatnonzero(B[p])) <= set(verts.tolist()) and verts.size == 4  # the quad facet


def test_warped_cloud_smoothed_gradients_and_divergence_identity():
    # Linear patch: every smoothed gradient (nodal domains and sub-cells) of a linear field is exact
    # (round-off, 1e-12 of |A|); and sum_I V_I grad~Psi_J(I) equals the boundary integral of
    # Psi_J n with the same face values, for every J (1e-12 of the largest entry).
    cloud = _warped_cloud()
    disc = spg.Discretization(cloud, spg.Options(integration="scni"))
    p = disc.points
    assert disc.counts["facet_fallback_points"] > 0
    A = np.array([[0.3, -0.2, 0.1], [0.5, 0.7, -0.4], [0.2, 0.1, 0.9]])
    u = cloud.X @ A.T
    G = np.stack([p.gradient_matrix(k) @ u for k in range(3)], axis=2)
    assert np.abs(G - A[None]).max() < 1e-12
    g = disc.smoothing_geometry
    sf, _ = facet_fallback(_face_values(disc, tolerate=True), g)
    b = np.flatnonzero(g["boundary"])
    Phi = sf.matrix()[b]
    boundary = Phi.T @ g["nda"][b]  # (N, 3)
    N = cloud.n
    lhs = np.stack([(p.gradient_matrix(k)[:N].T @ p.weight[:N]) for k in range(3)], axis=1)
    assert np.abs(lhs - boundary).max() < 1e-12 * np.abs(boundary).max()
