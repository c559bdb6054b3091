"""spg.geometry.facets (local facet queries) and spg.statics.topology (connected parts)."""
import numpy as np
import pytest
import skfem

import spg
from spg.geometry import facets
from spg.statics.topology import components


def brute_pairs(plo, phi, flo, fhi):
    ok = np.all(plo[:, None, :] <= fhi[None, :, :], axis=2) & np.all(flo[None, :, :] <= phi[:, None, :], axis=2)
    return {(int(p), int(f)) for p, f in zip(*np.nonzero(ok))}


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_box_pairs_equals_brute_force(d, seed):
    rng = np.random.default_rng(seed)
    P, F = 400, 300
    plo = rng.uniform(0, 1, (P, d))
    phi = plo + rng.exponential(0.05, (P, d))
    flo = rng.uniform(0, 1, (F, d))
    fhi = flo + rng.exponential(0.08, (F, d))
    fhi[:20, 0] = flo[:20, 0]  # flat boxes (axis-aligned facets)
    fhi[20:25] = flo[20:25] + 0.9  # a few huge ones
    indptr, idx = facets.box_pairs(plo, phi, flo, fhi)
    got = [(p, int(f)) for p in range(P) for f in idx[indptr[p]:indptr[p + 1]]]
    assert len(got) == len(set(got))  # each pair once
    assert set(got) == brute_pairs(plo, phi, flo, fhi)


def test_boundary_normals_on_a_square():
    cloud = spg.ParticleCloud.grid((0, 0), (2, 1), (4, 2))
    pts = np.array([[0.3, 0.0], [2.0, 0.7], [0.9, 1.0], [0.0, 0.2], [1.0, 0.5], [3.0, 0.0]])
    n = facets.boundary_normals(cloud, pts)
    np.testing.assert_array_equal(n, [[0, -1], [1, 0], [0, 1], [-1, 0], [0, 0], [0, 0]])
    assert facets.boundary_normals(spg.ParticleCloud.grid((0, 0), (1, 1), (3, 3), periodic=True), pts) is None


def test_winding_numbers():
    sq = spg.ParticleCloud.grid((0, 0), (1, 1), (3, 3), jitter=0.2)
    np.testing.assert_allclose(facets.winding_numbers(sq, [[0.5, 0.5], [2.0, 0.5], [0.999, 0.001]]), [1, 0, 1],
                               atol=1e-12)
    for cell in ("tet", "hex"):
        cube = spg.ParticleCloud.grid((0, 0, 0), (1, 1, 1), (2, 2, 2), cell=cell, jitter=0.2)
        np.testing.assert_allclose(facets.winding_numbers(cube, [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5]]), [1, 0],
                                   atol=1e-12)


def test_hanging_nodes_none_on_valid_meshes():
    for cloud in (spg.ParticleCloud.grid((0, 0), (1, 1), (5, 3), jitter=0.3, cell="tri"),
                  spg.ParticleCloud.grid((0, 0, 0), (1, 1, 1), (2, 3, 2), cell="hex"),
                  spg.ParticleCloud.from_mesh(skfem.MeshTri.init_lshaped().refined(2))):
        p, f = facets.hanging_nodes(cloud)
        assert p.size == 0


def test_facets_near_is_local_for_thin_bodies():
    cloud = spg.ParticleCloud.grid((0, 0), (1, 1), (2000, 1))
    reach = np.tile([1e-4, 0.3], (cloud.n, 1))
    indptr, _ = facets.facets_near(cloud, cloud.X, reach)
    # 1e-4 each side covers at most 2 facet widths of 5e-4, plus the end edges near x = 0, 1
    assert np.diff(indptr).max() <= 5


def test_components_labels():
    one = spg.ParticleCloud.grid((0, 0), (1, 1), (3, 3))
    assert np.array_equal(components(one), np.zeros(one.n, int))
    # three triangles: two share a node, one is apart
    X = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [2, 1], [5, 5], [6, 5], [5, 6]], float)
    cloud = spg.ParticleCloud.from_arrays(X, [[5, 6, 7], [0, 1, 2], [1, 4, 3]], "tri")
    assert np.array_equal(components(cloud), [0, 0, 0, 0, 0, 1, 1, 1])
    torus = spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), periodic=True)
    assert np.array_equal(components(torus), np.zeros(torus.n, int))
