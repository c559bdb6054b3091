"""Hostile input: every case of the issue "Real geometry and hostile input" that spg used to
accept silently (garbage out), fail on with an unclear error, or hang on.

Each test expects either the specific spg error (type and a message fragment naming the
argument / what is allowed) or, for an accepted convenience, the same answer as the explicit
form. Cases whose fix needs a call in ``spg/model.py`` or ``spg/materials/`` (owned by other
developers) were tested here against the helpers first; the calls are wired in now and the
model-level tests check them directly.
"""
import time

import numpy as np
import pytest

import spg
from spg.core import validate
from spg.statics.boundary import Dirichlet, Traction, as_conditions, body_force_values, dirichlet_dofs, traction_points
from spg.core.errors import InputError, InputTypeError, MeshError, SingularSystemError, SolverError
from spg.geometry.facets import facets_near
from spg.integration import build_rule
from spg.statics.solvers import solve_linear
from spg.statics.topology import check_components_constrained, components

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def unit_grid(n=4, jitter=0.0):
    return spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (n, n), jitter=jitter)


def strain_material(E=1.0):
    return spg.LinearElastic(E, 0.3, plane="strain")


def left(X):
    return X[:, 0] == 0.0


def right_facets(x):
    return np.isclose(x[:, 0], 1.0)


def two_squares(gap=2.0, n=4):
    a = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (n, n))
    b = spg.ParticleCloud.grid((1.0 + gap, 0.0), (2.0 + gap, 1.0), (n, n))
    X = np.concatenate([a.X, b.X])
    cells = np.concatenate([a.cells, b.cells + a.n])
    return spg.ParticleCloud.from_arrays(X, cells, "quad"), a


# ---------------------------------------------------------------------------- disconnected parts
def test_disconnected_parts_free_part_is_named():
    cloud, single = two_squares()
    labels = components(cloud)
    assert np.array_equal(np.bincount(labels), [single.n, single.n])
    dofs, _ = dirichlet_dofs(cloud, [Dirichlet(left, 0.0)], "gmf")
    with pytest.raises(SingularSystemError, match=r"part 1 \(25 particles.*bounding box \[3\. 0\.\] \.\. \[4\. 1\.\]"):
        check_components_constrained(cloud, dofs)


def test_disconnected_parts_solve_never_returns_garbage():
    cloud, _ = two_squares()
    model = spg.LinearModel(cloud, strain_material())
    # without the component check in LinearModel.solve the direct solve's residual check fires
    with pytest.raises(np.linalg.LinAlgError):
        model.solve(dirichlet=[Dirichlet(left, 0.0)], traction=[Traction(right_facets, (1.0, 0.0))])


def test_direct_solve_residual_is_checked():
    # a singular but consistent-looking system: two identical rows, inconsistent right-hand side
    import scipy.sparse as sp

    A = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [1.0, 1.0 + 1e-17, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises((SolverError, SingularSystemError)):
        solve_linear(A, np.array([1.0, -1.0, 0.0]), "direct")


# ---------------------------------------------------------------------------- meshes accepted silently
def test_duplicate_cells_are_refused():
    with pytest.raises(MeshError, match="duplicate tri cells 0 and 2"):
        spg.ParticleCloud.from_arrays(SQUARE, [[0, 1, 2], [0, 2, 3], [0, 1, 2]], "tri")
    with pytest.raises(MeshError, match="duplicate quad cells 0 and 1"):
        spg.ParticleCloud.from_arrays(SQUARE, [[0, 1, 2, 3], [0, 1, 2, 3]], "quad")


def test_unit_square_covered_twice_is_refused():
    # both diagonal splits of the square: total cell area 2
    with pytest.raises(MeshError, match="overlapping tri cells"):
        spg.ParticleCloud.from_arrays(SQUARE, [[0, 1, 2], [0, 2, 3], [0, 1, 3], [1, 2, 3]], "tri")


def test_triangle_inside_triangle_is_refused():
    X = np.array([[0, 0], [1, 0], [0, 1], [0.2, 0.2], [0.4, 0.2], [0.2, 0.4]], float)
    with pytest.raises(MeshError, match="covered 2 times"):
        spg.ParticleCloud.from_arrays(X, [[0, 1, 2], [3, 4, 5]], "tri")


def test_overlapping_separate_squares_are_refused():
    X = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.25], [1.5, 0.25], [1.5, 1.25], [0.5, 1.25]], float)
    with pytest.raises(MeshError, match="overlapping cells"):
        spg.ParticleCloud.from_arrays(X, [[0, 1, 2, 3], [4, 5, 6, 7]], "quad")


def test_nested_cube_is_refused_in_3d():
    outer = spg.ParticleCloud.grid((0, 0, 0), (1, 1, 1), (1, 1, 1), cell="hex")
    inner = spg.ParticleCloud.grid((0.3, 0.3, 0.3), (0.6, 0.6, 0.6), (1, 1, 1), cell="hex")
    X = np.concatenate([outer.X, inner.X])
    cells = np.concatenate([outer.cells, inner.cells + outer.n])
    with pytest.raises(MeshError, match="covered 2 times"):
        spg.ParticleCloud.from_arrays(X, cells, "hex")


def test_hanging_node_is_refused():
    # coarse quad [0,1]^2 next to two fine quads on [1,2] x [0,1]: node 7 at (1, 0.5) hangs
    X = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 0], [2, 0.5], [2, 1], [1, 0.5]], float)
    with pytest.raises(MeshError, match=r"hanging node: particle 7 at \[1\.  0\.5\]"):
        spg.ParticleCloud.from_arrays(X, [[0, 1, 2, 3], [1, 4, 5, 7], [7, 5, 6, 2]], "quad")
    # a conforming triangulation of the same nodes is accepted and has area 2
    tri = [[0, 1, 7], [0, 7, 2], [0, 2, 3], [1, 4, 5], [1, 5, 7], [7, 5, 6], [7, 6, 2]]
    assert spg.ParticleCloud.from_arrays(X, tri, "tri").total_volume == pytest.approx(2.0, rel=1e-14)


# ---------------------------------------------------------------------------- material scale
def _linear_field(X):
    return np.stack([1e-3 * (X[:, 0] + 2 * X[:, 1]), 1e-3 * (3 * X[:, 0] - X[:, 1])], axis=1)


@pytest.mark.parametrize("E", [1e-200, 1e160, 1e200])
def test_extreme_modulus_gives_the_patch_solution(E):
    # displacement-driven linear patch on a regular grid: the answer does not depend on E
    cloud = unit_grid(4)
    bnd = np.zeros(cloud.n, bool)
    bnd[cloud.boundary_particles] = True
    sol = spg.LinearModel(cloud, strain_material(E)).solve(dirichlet=[Dirichlet(bnd, _linear_field)])
    err = np.abs(sol.coefficients - _linear_field(cloud.X)).max() / 1e-3
    assert err < 1e-10


@pytest.mark.parametrize("E", [1e-200, 1e200])
def test_extreme_modulus_scales_the_traction_solution(E):
    # u is proportional to 1/E: E * u(E) must equal u(1)
    cloud = unit_grid(4)
    bcs = [Dirichlet(left, 0.0)]
    load = [Traction(right_facets, (1.0, 0.5))]
    ref = spg.LinearModel(cloud, strain_material(1.0)).solve(dirichlet=bcs, traction=load).coefficients
    got = spg.LinearModel(cloud, strain_material(E)).solve(dirichlet=bcs, traction=load).coefficients
    np.testing.assert_allclose(got * E, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_modulus_validators():
    assert validate.positive_float("E", 2) == 2.0
    with pytest.raises(InputTypeError, match=r"E must be a real number, got None"):
        validate.positive_float("E", None)
    with pytest.raises(InputTypeError, match=r"E must be a real number, got \(1\+1j\)"):
        validate.positive_float("E", 1 + 1j)
    with pytest.raises(InputTypeError, match="E must be a real number, got True"):
        validate.positive_float("E", True)
    with pytest.raises(InputError, match=r"E must be in \(0, inf\), got -1\.0"):
        validate.positive_float("E", -1.0)
    with pytest.raises(InputError, match="E must be finite"):
        validate.positive_float("E", float("inf"))


def test_material_refuses_none_and_complex_modulus():
    with pytest.raises(InputTypeError, match="E must be a real number"):
        spg.LinearElastic(None, 0.3, plane="strain")
    with pytest.raises(InputTypeError, match="E must be a real number"):
        spg.LinearElastic(1 + 1j, 0.3, plane="strain")


# ---------------------------------------------------------------------------- Dirichlet components
def test_boolean_components_are_refused():
    with pytest.raises(InputTypeError, match=r"components\[0\] .*got the boolean True"):
        Dirichlet(left, 0.0, components=[True, False])


def test_fractional_components_are_refused():
    with pytest.raises(InputTypeError, match=r"components\[0\] must be a component index .*got 0\.7"):
        Dirichlet(left, 0.0, components=[0.7, 1.2])


@pytest.mark.parametrize("conv", [0, "x", [0], ("x",), np.int64(0)])
def test_single_component_conveniences(conv):
    cloud = unit_grid(2)
    want = dirichlet_dofs(cloud, [Dirichlet(left, 0.5, components=[0])], "gmf")
    got = dirichlet_dofs(cloud, [Dirichlet(left, 0.5, components=conv)], "gmf")
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert np.all(want[0] % 2 == 0)  # x components only


def test_bad_component_names_and_ranges():
    with pytest.raises(InputError, match="axis names 'x', 'y', 'z', got 'q'"):
        Dirichlet(left, 0.0, components="q")
    with pytest.raises(InputError, match=r"out of range for dimension 2 \(allowed: 0\.\.1"):
        dirichlet_dofs(unit_grid(2), [Dirichlet(left, 0.0, components="z")], "gmf")
    with pytest.raises(InputError, match="must be in 0..2"):
        Dirichlet(left, 0.0, components=[5])
    with pytest.raises(InputError, match="is empty"):
        Dirichlet(left, 0.0, components=[])


# ---------------------------------------------------------------------------- Dirichlet where / value
def test_mask_instead_of_callable_is_accepted():
    cloud = unit_grid(3)
    a = dirichlet_dofs(cloud, [Dirichlet(left, (0.1, 0.2))], "gmf")
    b = dirichlet_dofs(cloud, [Dirichlet(cloud.X[:, 0] == 0.0, (0.1, 0.2))], "gmf")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_mask_of_wrong_length_names_the_condition():
    cloud = unit_grid(3)
    with pytest.raises(InputError, match=r"dirichlet\[0\] selector must return a boolean array of shape \(16,\)"):
        dirichlet_dofs(cloud, [Dirichlet(np.ones(5, bool), 0.0)], "gmf")


def test_integer_where_is_refused():
    with pytest.raises(InputTypeError, match="Dirichlet.where must be a callable"):
        Dirichlet(3, 0.0)


def test_three_vector_constant_in_2d():
    with pytest.raises(InputError, match=r"dirichlet\[0\]\.value must be a scalar or a vector of 2 components"):
        dirichlet_dofs(unit_grid(2), [Dirichlet(left, (1.0, 2.0, 3.0))], "gmf")
    with pytest.raises(InputError, match=r"traction\[0\]\.value must be a scalar or a vector of 2 components"):
        traction_points(unit_grid(2), [Traction(right_facets, (1.0, 2.0, 3.0))])


def test_non_numeric_value_is_refused():
    with pytest.raises(InputTypeError, match="Dirichlet.value must be an array of real numbers, got 'zero'"):
        Dirichlet(left, "zero")


# ---------------------------------------------------------------------------- tractions
def test_scalar_traction_is_refused_with_the_pressure_hint():
    with pytest.raises(InputError, match=r"got the scalar -1\.0; .*Traction\.pressure"):
        Traction(right_facets, -1.0)


def test_pressure_load_is_minus_p_times_the_normal():
    cloud = unit_grid(3)
    x1, n1, t1 = traction_points(cloud, [Traction.pressure(right_facets, 2.5)])
    x2, n2, t2 = traction_points(cloud, [Traction(right_facets, (-2.5, 0.0))])  # n = (1, 0) on x = 1
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-15)
    # a callable pressure p(x)
    x3, n3, t3 = traction_points(cloud, [Traction.pressure(right_facets, lambda x: 1.0 + x[:, 1])])
    w = np.linalg.norm(t2, axis=1) / 2.5
    np.testing.assert_allclose(t3[:, 0], -(1.0 + x3[:, 1]) * w, rtol=1e-14)


def test_one_argument_traction_callable_is_accepted():
    cloud = unit_grid(3)
    one = traction_points(cloud, [Traction(right_facets, lambda x: np.stack([x[:, 1], 0 * x[:, 1]], 1))])[2]
    two = traction_points(cloud, [Traction(right_facets, lambda x, n: np.stack([x[:, 1], 0 * x[:, 1]], 1))])[2]
    np.testing.assert_array_equal(one, two)
    with pytest.raises(InputTypeError, match="accepts neither one nor two positional arguments"):
        Traction(right_facets, lambda: 1.0)


def test_single_conditions_not_in_a_list():
    cloud = unit_grid(3)
    d = Dirichlet(left, 0.0)
    t = Traction(right_facets, (1.0, 0.0))
    assert as_conditions(d, Dirichlet, "dirichlet") == [d]
    assert np.array_equal(dirichlet_dofs(cloud, d, "gmf")[0], dirichlet_dofs(cloud, [d], "gmf")[0])
    np.testing.assert_array_equal(traction_points(cloud, t)[2], traction_points(cloud, [t])[2])
    with pytest.raises(InputTypeError, match=r"traction\[0\] must be a spg.Traction, got Dirichlet"):
        traction_points(cloud, [d])
    with pytest.raises(InputTypeError, match="dirichlet must be a spg.Dirichlet or a list of them"):
        dirichlet_dofs(cloud, "left", "gmf")


def test_model_accepts_single_conditions():
    cloud = unit_grid(3)
    model = spg.LinearModel(cloud, strain_material())
    d, t = Dirichlet(left, 0.0), Traction(right_facets, (1.0, 0.0))
    a = model.solve(dirichlet=d, traction=t).coefficients
    b = model.solve(dirichlet=[d], traction=[t]).coefficients
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------- body force
def test_constant_body_force_is_broadcast():
    x = np.zeros((4, 2))
    np.testing.assert_array_equal(body_force_values((0, -9.81), x), np.tile([0.0, -9.81], (4, 1)))
    np.testing.assert_array_equal(body_force_values(lambda y: np.tile([0.0, -9.81], (len(y), 1)), x),
                                  body_force_values((0, -9.81), x))
    with pytest.raises(InputError, match="body_force must be a callable b\\(x\\) -> \\(q, 2\\) or a constant vector"):
        body_force_values((0, 1, 2), x)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_body_force_is_named(bad):
    x = np.zeros((3, 2))
    with pytest.raises(InputError, match="body_force\\(x\\) must be finite"):
        body_force_values(lambda y: np.full(y.shape, bad), x)
    # through the model (no body_force validation there yet): the solver names the loads
    model = spg.LinearModel(unit_grid(3), strain_material())
    with pytest.raises(InputError, match="body_force.*finite"):
        model.solve(dirichlet=[Dirichlet(left, 0.0)], body_force=lambda y: np.full(y.shape, bad))


def test_model_accepts_constant_body_force():
    model = spg.LinearModel(unit_grid(3), strain_material())
    a = model.solve(dirichlet=[Dirichlet(left, 0.0)], body_force=(0.0, -9.81)).coefficients
    b = model.solve(dirichlet=[Dirichlet(left, 0.0)],
                    body_force=lambda y: np.tile([0.0, -9.81], (len(y), 1))).coefficients
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------- solver arguments
@pytest.mark.parametrize("tol", [10.0, 1.0, -1.0, 0.0, np.nan])
def test_bad_amg_tolerance(tol):
    model = spg.LinearModel(unit_grid(3), strain_material())
    with pytest.raises(InputError, match="tol must be"):
        model.solve(dirichlet=[Dirichlet(left, 0.0)], traction=[Traction(right_facets, (1.0, 0.0))],
                    solver="amg", tol=tol)


def test_amg_solution_matches_direct():
    model = spg.LinearModel(unit_grid(4), strain_material())
    kw = dict(dirichlet=[Dirichlet(left, 0.0)], traction=[Traction(right_facets, (1.0, 0.0))])
    a = model.solve(solver="amg", tol=1e-10, **kw).coefficients
    b = model.solve(solver="direct", **kw).coefficients
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * np.abs(b).max())


def test_bad_solver_name_and_type():
    import scipy.sparse as sp

    A = sp.identity(3, format="csr")
    with pytest.raises(InputError, match="solver must be one of"):
        solve_linear(A, np.ones(3), "lu")
    with pytest.raises(InputTypeError, match="solver must be one of"):
        solve_linear(A, np.ones(3), 3)
    with pytest.raises(InputTypeError, match="tol must be a real number"):
        solve_linear(A, np.ones(3), "direct", tol="1e-8")


# ---------------------------------------------------------------------------- grid arguments
def test_periodic_must_be_a_boolean():
    with pytest.raises(InputTypeError, match="periodic must be True or False, got 'no'"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), periodic="no")
    with pytest.raises(InputTypeError, match="periodic must be True or False"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), periodic=1)


def test_seed_must_be_an_integer():
    with pytest.raises(InputTypeError, match="seed must be an integer, got 'abc'"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), jitter=0.1, seed="abc")
    with pytest.raises(InputError, match="seed must be >= 0"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), jitter=0.1, seed=-3)
    a = spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), jitter=0.1, seed=np.int64(5))
    b = spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), jitter=0.1, seed=5)
    np.testing.assert_array_equal(a.X, b.X)


@pytest.mark.parametrize("shape", ["44", ("4", "4"), np.array(["4", "4"]), (True, 4)])
def test_grid_shape_given_as_strings(shape):
    with pytest.raises(InputTypeError, match="shape must be"):
        spg.ParticleCloud.grid((0, 0), (1, 1), shape)


def test_grid_corner_and_jitter_types():
    with pytest.raises(InputTypeError, match="lower must be a vector of 2 or 3"):
        spg.ParticleCloud.grid("00", (1, 1), (4, 4))
    with pytest.raises(InputTypeError, match="jitter must be a real number"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), jitter="0.1")
    with pytest.raises(InputTypeError, match="cell must be a string"):
        spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4), cell=4)


def test_from_arrays_types():
    with pytest.raises(InputTypeError, match="points must be an"):
        spg.ParticleCloud.from_arrays([["0", "0"], ["1", "0"], ["0", "1"]], [[0, 1, 2]], "tri")
    with pytest.raises(InputTypeError, match="cells must hold integer node indices"):
        spg.ParticleCloud.from_arrays(SQUARE[:3], [[True, False, True]], "tri")
    with pytest.raises(InputTypeError, match="cell_type must be one of"):
        spg.ParticleCloud.from_arrays(SQUARE[:3], [[0, 1, 2]], 3)


# ---------------------------------------------------------------------------- hangs and memory
def test_aspect_ratio_1e4_facet_search_is_local():
    # 10000 x 1 cells: each particle used to be padded by the largest facet (the unit end edge)
    cloud = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (10000, 1))
    assert cloud.n == 20002
    t0 = time.perf_counter()
    rule = build_rule(cloud, "spg", "corner")
    elapsed = time.perf_counter() - t0
    assert np.all(np.isfinite(rule.stress_points))
    # candidate facets per particle stay bounded (a few neighbours, not thousands)
    off = rule.stress_points - rule.nodal_points[:, None, :]
    below = np.maximum(-off.min(axis=1), 0)
    above = np.maximum(off.max(axis=1), 0)
    indptr, _ = facets_near(cloud, rule.nodal_points, below, above)
    assert np.diff(indptr).max() <= 6
    assert elapsed < 30.0


@pytest.mark.parametrize("dilation", [50, 10, 8.0, (1.5, 60.0)])
def test_huge_dilation_is_refused_before_any_work(dilation):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"dilation .* is too large .*at most 7.77 on every axis in 2D"):
        spg.LinearModel(spg.ParticleCloud.grid((0, 0), (1, 1), (30, 30)), strain_material(), dilation=dilation)
    assert time.perf_counter() - t0 < 5.0


def test_dilation_bound_in_3d():
    cloud = spg.ParticleCloud.grid((0, 0, 0), (1, 1, 1), (2, 2, 2), cell="hex")
    with pytest.raises(InputError, match=r"at most 2.34 on every axis in 3D"):
        spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3), dilation=3.0)


def test_large_dilation_warns_about_the_cost():
    with pytest.warns(UserWarning, match="dilation .* is large"):
        spg.LinearModel(unit_grid(3), strain_material(), dilation=5.0)


@pytest.mark.parametrize("bad", ["1.5", None, True, [1.5, 1.5, 1.5]])
def test_dilation_types(bad):
    with pytest.raises((InputError, InputTypeError), match="dilation must be"):
        spg.LinearModel(unit_grid(3), strain_material(), dilation=bad)


# ---------------------------------------------------------------------------- evaluation points
def test_points_validator():
    np.testing.assert_array_equal(validate.points_array("points", [0.5, 0.5], 2), [[0.5, 0.5]])
    with pytest.raises(InputError, match=r"points must have shape \(P, 2\).*got shape \(3, 3, 2\); reshape"):
        validate.points_array("points", np.zeros((3, 3, 2)), 2)
    with pytest.raises(InputError, match=r"points must have shape \(P, 2\)"):
        validate.points_array("points", np.zeros((4, 3)), 2)
    with pytest.raises(InputError, match="points must be finite"):
        validate.points_array("points", [[0.0, np.nan]], 2)


def test_evaluation_with_a_3d_point_array():
    model = spg.LinearModel(unit_grid(3), strain_material())
    sol = model.solve(dirichlet=[Dirichlet(left, 0.0)], traction=[Traction(right_facets, (1.0, 0.0))])
    with pytest.raises(InputError, match=r"points must have shape \(P, 2\)"):
        sol.displacement(np.full((3, 3, 2), 0.5))


def test_material_given_as_a_tuple():
    with pytest.raises(InputTypeError, match="material must be a LinearElastic"):
        spg.LinearModel(unit_grid(3), (1.0, 0.3))


def test_unsolvable_statics_are_refused_with_what_to_use():
    """RK takes no Dirichlet data and a torus has no boundary: such static problems are singular, so
    solve refuses them and names the alternative instead of failing in the linear solver."""
    mat = strain_material()
    with pytest.raises(InputError, match="use approximation='gmf'"):
        spg.LinearModel(unit_grid(3), mat, approximation="rk").solve(traction=[Traction(right_facets, (1.0, 0.0))])
    torus = spg.ParticleCloud.grid((0, 0), (1, 1), (6, 6), periodic=True)
    with pytest.raises(InputError, match="periodic=False"):
        spg.LinearModel(torus, mat).solve()
