"""Verification: a body of two separate unit squares.

With Dirichlet data on one square only, the other is free (three rigid-body modes): the
component check must refuse it and name it. With both held, nothing couples the squares
(their gap exceeds every kernel support), so each must solve exactly like a model of the
single square with the same data.
"""
import numpy as np
import pytest

import spg
from spg.statics.boundary import dirichlet_dofs
from spg.statics.topology import check_components_constrained, components

pytestmark = pytest.mark.verification

GAP = 2.0  # far larger than the supports (dilation 1.5 x spacing 0.25)
N = 4


def squares():
    a = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (N, N), jitter=0.2, seed=3)
    b = spg.ParticleCloud.from_arrays(a.X + [1.0 + GAP, 0.0], a.cells, "quad")  # a translated copy
    both = spg.ParticleCloud.from_arrays(np.concatenate([a.X, b.X]), np.concatenate([a.cells, a.cells + a.n]), "quad")
    return a, both


def material():
    return spg.LinearElastic(1.0, 0.3, plane="strain")


def test_components_of_two_squares():
    a, both = squares()
    labels = components(both)
    assert np.array_equal(labels, np.repeat([0, 1], a.n))
    assert np.array_equal(components(a), np.zeros(a.n, int))


def test_free_square_is_refused_and_named():
    a, both = squares()
    dofs, _ = dirichlet_dofs(both, [spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)], "gmf")
    with pytest.raises(spg.SingularSystemError,
                       match=rf"2 disconnected parts and part 1 \({a.n} particles, first particle {a.n}, bounding "
                             r"box \[3\. 0\.\] \.\. \[4\. 1\.\]\) is not held: its translation x; translation y; "
                             r"rotation are free"):
        check_components_constrained(both, dofs)
    # one component of one particle held leaves the others free: still refused
    dofs2, _ = dirichlet_dofs(both, [spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0),
                                     spg.Dirichlet(lambda X: X[:, 0] == 1.0 + GAP, 0.0, components=[0])], "gmf")
    with pytest.raises(spg.SingularSystemError, match="part 1 .*translation y"):
        check_components_constrained(both, dofs2)


def test_free_square_never_solves_to_garbage():
    _, both = squares()
    model = spg.LinearModel(both, material())
    for load_x in (1.0, 2.0 + GAP):  # load on the held square (consistent) or on the free one
        with pytest.raises(np.linalg.LinAlgError):
            model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)],
                        traction=[spg.Traction(lambda x, L=load_x: np.isclose(x[:, 0], L), (1.0, 0.3))])


def test_both_held_each_solves_like_the_single_square():
    a, both = squares()
    x_b = 1.0 + GAP
    single = spg.LinearModel(a, material()).solve(
        dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)],
        traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1.0), (1.0, 0.3))],
        body_force=lambda x: np.tile([0.0, -0.5], (len(x), 1)))
    dofs, _ = dirichlet_dofs(both, [spg.Dirichlet(lambda X: (X[:, 0] == 0.0) | (X[:, 0] == x_b), 0.0)], "gmf")
    check_components_constrained(both, dofs)  # both held: no error
    sol = spg.LinearModel(both, material()).solve(
        dirichlet=[spg.Dirichlet(lambda X: (X[:, 0] == 0.0) | (X[:, 0] == x_b), 0.0)],
        traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1.0) | np.isclose(x[:, 0], x_b + 1.0), (1.0, 0.3))],
        body_force=lambda x: np.tile([0.0, -0.5], (len(x), 1)))
    ref = single.coefficients
    scale = np.abs(ref).max()
    assert scale > 0.1  # a real deformation, not a trivial zero solution
    np.testing.assert_allclose(sol.coefficients[: a.n], ref, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(sol.coefficients[a.n:], ref, rtol=0, atol=1e-10 * scale)
