"""Bond-based failure (the effect ``failure``, spg.explicit.failure): bad input refused before any
work, a bar pulled apart separates with mass, momentum and the energy book conserved to
round-off, a crack closed again by a reversed load does not heal through resets, and the resets
after the separation succeed: they leave out the source-mesh cells across the crack and carry
their material with the particles (spg.geometry.cut).

The pulled bar: a 2D plane-strain elastic steel bar (100 x 20 mm, 41 x 9 particles) whose halves
start at -20 / +20 m/s. The step in the initial velocity loads the middle section at once with
the stress ``rho c v`` of an impact at 20 m/s (c = sqrt(E (1 - nu) / ((1 + nu)(1 - 2 nu) rho)),
the plane-strain P-wave speed, 6.8 km/s): a strain of about ``v / c = 3e-3`` there. With a
critical bond stretch of 1e-3 only the bonds of the middle section reach it at first; a bond
of the far ends never does (the unloading waves do not stretch them beyond it, checked below).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import spg
from spg.explicit.body import Body
from spg.explicit.conditions import Prescribed
from spg.explicit.failure import MOMENT_RATIO, Failure, crosses_crack
from spg.explicit.integrator import ResetTrigger
from spg.explicit.job import Job
from tests.unit.scene_changes import with_changes

L, H = 0.1, 0.02
GRID = (40, 8)
RHO, E, NU = 7800.0, 2e11, 0.3
V = 20.0

BASE = {
    "scene": {"name": "f", "dim": 2, "end_time": 2e-6, "effects": ["plasticity", "failure"]},
    "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01},
    "discretization": {"integration": "spg", "approximation": "rk"},
    "material": {"model": "j2", "density": RHO, "E": E, "nu": NU, "yield_stress": 4e8, "hardening": 1e8},
    "initial": {"velocity": [1.0, 0.0]},
    "failure": {"criterion": ["plastic_strain"], "plastic_strain": 0.3},
}


def scene(**changes):
    return with_changes(BASE, **changes)


@pytest.mark.parametrize("changes, match", [
    ({"failure": {"criterion": ["principal_stress"]}}, r"failure.principal_stress \(its critical value\) is missing"),
    ({"failure": {"criterion": ["bond_stretch"], "bond_stretch": -0.1}}, "failure.bond_stretch"),
    ({"failure": {"criterion": ["plastic_strain"], "plastic_strain": -1.0}}, "failure.plastic_strain"),
    ({"failure": {"criterion": ["principal_stress"], "principal_stress": 0.0}}, "failure.principal_stress"),
    ({"failure": {"criterion": ["shear_strain"], "shear_strain": float("nan")}}, "failure.shear_strain"),
    ({"failure": {"criterion": ["plastic_strain", "plastic_strain"], "plastic_strain": 0.3}}, "twice"),
    ({"failure": {"criterion": ["toughness"], "plastic_strain": 0.3}}, "failure.criterion"),
    ({"failure": {"criterion": ["plastic_strain"], "plastic_strain": 0.3, "bond_stretch": 0.1}},
     "failure.bond_stretch is given but failure.criterion"),
    ({"failure": {"plastic_strain": 0.3, "check_every": 0}}, "failure.check_every"),
    ({"failure": {"plastic_strain": 0.3, "typo": 1}}, "typo"),
    ({"scene__effects": ["failure"], "material": {"model": "elastic", "density": RHO, "E": E, "nu": NU}},
     "needs 'plasticity' in scene.effects"),
    ({"discretization": {"integration": "scni", "approximation": "rk"}}, "discretization.integration = 'scni'"),
    ({"discretization": {"approximation": "rk"}}, "discretization.integration = 'scni'"),  # the default
    ({"discretization": {"integration": "gauss", "approximation": "gmf"}}, "discretization.integration = 'gauss'"),
    ({"scene__effects": ["plasticity"]}, r"\[failure\] is given but scene.effects does not name 'failure'"),
])
def test_bad_failure_input_is_refused_before_any_work(changes, match):
    with pytest.raises(spg.InputError, match=match):
        spg.Scene.from_dict(scene(**changes))


def test_a_stress_criterion_needs_no_plasticity():
    s = spg.Scene.from_dict(scene(**{"scene__effects": ["failure"],
                                     "material": {"model": "elastic", "density": RHO, "E": E, "nu": NU},
                                     "failure": {"criterion": ["principal_stress", "bond_stretch"],
                                                 "principal_stress": 1e9, "bond_stretch": 0.01}}))
    assert "failure" in s.effects
    assert "damage" in s.fields or "damage" in spg.scene.scene.output_fields(s.effects)


def test_crack_discs_cut_segments_that_cross_them_only():
    # one broken bond from (0, 0) to (1, 0): its disc is the plane x = 0.5 within radius 0.75
    a, b = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    Xi = np.array([[0.0, 0.5], [0.0, 0.9], [0.6, 0.0], [0.0, 0.0]])
    Xj = np.array([[1.0, 0.5], [1.0, 0.9], [1.0, 0.0], [0.4, 0.7]])
    assert crosses_crack(Xi, Xj, a, b).tolist() == [True, False, False, False]


def _bar(criterion=None, approximation="rk"):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [L, H], GRID, cell="quad")
    eff = Failure(criterion or {"criterion": ["bond_stretch"], "bond_stretch": 1e-3}, 2)
    mat = spg.LinearElastic(E, NU, plane="strain")
    body = Body(cloud, mat, RHO, spg.Options(integration="spg", approximation=approximation), hooks=[eff])
    return cloud, body, eff


def _half(cloud):
    return cloud.X[:, 0] > L / 2


def _cross_pairs(body, right):
    """(owner, neighbour) pairs of the body's integration points that join the two halves."""
    p = body.points
    rows = np.repeat(np.arange(p.n_points), np.diff(p.indptr))
    own = p.parent[rows]
    return int(np.sum(right[own] != right[p.indices]))


@pytest.mark.parametrize("approximation", ["rk", "gmf"])
def test_a_bar_pulled_apart_separates_and_conserves_mass_and_momentum(approximation):
    cloud, body, eff = _bar(approximation=approximation)
    right = _half(cloud)
    v = np.zeros((cloud.n, 2))
    v[:, 0] = np.where(right, V, -V)
    mass0 = body.mass.copy()
    p0 = mass0 @ v
    assert _cross_pairs(body, right) > 0
    hist = []
    job = Job(body, v, end_time=4e-5, effects=[eff], reset=ResetTrigger(interval=100),
              callback=lambda j: hist.append((j.integ.time, j.body.mass @ j.integ.v, j.monitor.error())))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no energy warning, no failed reset
        job.run(progress=False)
    P = np.array([h[1] for h in hist])
    err = np.array([h[2] for h in hist])
    # mass: the lumped masses are not touched; momentum sum m_J v_J: to round-off of its scale.
    # The internal forces of a point sum to zero to round-off times the condition of its moment
    # matrix, which a cut point may have up to 1 / MOMENT_RATIO (= 1e3) worse than an intact one:
    # the bound is steps * eps / MOMENT_RATIO of the scale (measured: 1.7e-13 RK, 1.2e-12 GMF,
    # against 1e-16 without failure)
    assert np.array_equal(body.mass, mass0)
    scale = float(mass0 @ np.abs(v[:, 0]))
    assert np.max(np.abs(P - p0)) <= len(hist) * np.finfo(float).eps / MOMENT_RATIO * scale
    # the energy book balances through every failure reset (reset_work booked)
    assert err.max() < 1e-10
    assert eff.counts["broken"] > 0 and eff.counts["failure_resets"] > 0 and eff.counts["failed_resets"] == 0
    # no pair of the approximation joins the halves: the bar is cut in two
    assert _cross_pairs(body, right) == 0
    # the halves fly apart: the gap between them grows to about 2 V t minus the elastic rebound
    x = body.positions(job.integ.d)
    assert np.all(np.isfinite(x))
    gap = x[right, 0].min() - x[~right, 0].max()
    h = L / GRID[0]
    assert gap > h + 0.5 * 2 * V * 4e-5
    # the far ends keep their bonds: failure is where the bar was overstretched, not everywhere
    f = job.fields()
    ends = (cloud.X[:, 0] < 0.2 * L) | (cloud.X[:, 0] > 0.8 * L)
    assert f["damage"][ends].max() == 0.0
    assert np.all(np.isfinite(f["stress"]))


@pytest.mark.parametrize("approximation", ["rk", "gmf"])
def test_a_crack_closed_by_a_reversed_load_does_not_heal_through_resets(approximation):
    # The bar of the test above is cut in two; at t1 every velocity is reversed (an impulse
    # that sends the motion back the way it came) and the halves are set sliding along the crack
    # (+-SLIDE in y), so at 2 t1 they are back at about their first spacing across it but shifted
    # along it by one spacing h (the crack is closed: the particles of the two faces are back
    # within each other's supports, and pairs that were never bonds come within them), and at
    # 2 t1 reversed again, with a reference reset every 10 steps. The pairs the resets propose
    # across the closed crack are refused, no broken pair re-forms, and no integration point of
    # one half sees a particle of the other once the bar has separated. The critical stretch is
    # 2.5e-3, below the strain 3e-3 of the initial step, so the middle section breaks, but above
    # the 1e-3 of the other tests: there a band of several columns breaks and its particles, left
    # without an intact cell, become free mass points, which leaves the faces further apart than
    # a support (1.5 h) when the crack closes, and no pair across it is ever proposed.
    cloud, body, eff = _bar({"criterion": ["bond_stretch"], "bond_stretch": 2.5e-3}, approximation=approximation)
    right = _half(cloud)
    h = L / GRID[0]
    v = np.zeros((cloud.n, 2))
    v[:, 0] = np.where(right, V, -V)
    t1 = 1.0e-5
    slide = np.zeros((cloud.n, 2))
    slide[:, 1] = np.where(right, 1.0, -1.0) * h / (4.0 * t1)  # relative slide h over t1
    broken_seen, cross, gaps, flips = [], [], [], []

    def reverse(job):
        t = job.integ.time
        if len(flips) < 2 and t >= (len(flips) + 1) * t1:
            k0 = job.integ.kinetic()
            job.integ.u = -job.integ.u
            job.integ.v = -job.integ.v
            if not flips:
                job.integ.u = job.integ.u + slide
                job.integ.v = job.integ.v + slide
            job.monitor.external_work += job.integ.kinetic() - k0  # the impulse's work, booked
            flips.append(t)
        broken_seen.append(eff.broken.copy())
        cross.append(_cross_pairs(job.body, right))
        x = job.body.positions(job.integ.d)
        # the opening: the distance of the halves' mean positions (their centres of mass, up to the
        # half column of lighter boundary particles), which no free mass point's flight disturbs
        gaps.append((t, x[right, 0].mean() - x[~right, 0].mean()))

    job = Job(body, v, end_time=3e-5, effects=[eff], reset=ResetTrigger(interval=10), callback=reverse)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no energy warning, no failed reset
        job.run(progress=False)
    assert job.monitor.error() < 1e-10
    assert job.resets >= 10 and len(flips) == 2
    t, g = np.array(gaps).T
    # the crack opened and was closed again: near 2 t1 the halves are back at their first spacing
    g0 = cloud.X[right, 0].mean() - cloud.X[~right, 0].mean()
    opened = g[t <= t1].max() - g0
    assert opened > 0.5 * 2 * V * t1
    assert g[np.argmin(np.abs(t - flips[1]))] - g0 < 0.2 * opened
    # pairs across the crack were proposed by the resets and refused
    assert eff.counts["refused"] > 0
    # broken pairs are kept and never re-form (each set contains the one before)
    for a, b in zip(broken_seen, broken_seen[1:]):
        assert np.all(np.isin(a, b))
    # after the first separation no point of one half sees a particle of the other
    first = next(k for k, c in enumerate(cross) if c == 0)
    assert max(cross[first:]) == 0
    # and the halves part again after the second reversal
    assert g[-1] > g[np.argmin(np.abs(t - flips[1]))] + 0.5 * 2 * V * (t[-1] - flips[1])
    assert np.all(np.isfinite(body.positions(job.integ.d)))


def test_free_mass_points_fly_on_without_nan():
    # every bond breaks at once (a uniform stretch above the critical value): each particle
    # becomes a free mass point (value 1 at its own points, zero gradient), carries no stress
    # and keeps its velocity
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [L, H], (10, 2), cell="quad")
    eff = Failure({"criterion": ["bond_stretch"], "bond_stretch": 1e-4}, 2)
    body = Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO,
                spg.Options(integration="spg", approximation="rk"), hooks=[eff])
    v = np.zeros((cloud.n, 2))
    v[:, 0] = 2e3 * (cloud.X[:, 0] - L / 2)  # a uniform stretching rate of 2e3 / s
    seen = []
    job = Job(body, v, end_time=1e-5, effects=[eff],
              callback=lambda j: seen.append((j.resets, bool(eff.free.all()), j.integ.v.copy())))
    job.run(progress=False)
    assert eff.free.all()
    freed_at = next(r for r, f, _ in seen if f)  # resets before the reset that frees them
    after = [v for r, f, v in seen if r > freed_at]  # every step after that reset
    assert len(after) >= 2
    seen = {"v": after[0]}
    f, _ = body.internal_force(job.integ.d)
    assert np.all(f == 0.0)
    assert np.abs(job.integ.a).max() == 0.0
    np.testing.assert_array_equal(job.integ.v, seen["v"])  # no force: the velocities stay
    assert np.all(np.isfinite(body.positions(job.integ.d)))


def test_failure_state_survives_a_checkpoint(tmp_path):
    cloud, body, eff = _bar()
    right = _half(cloud)
    v = np.zeros((cloud.n, 2))
    v[:, 0] = np.where(right, V, -V)
    job = Job(body, v, end_time=6e-6, effects=[eff], checkpoint_every=5, checkpoint_dir=str(tmp_path))
    job.run(progress=False, max_steps=7)
    cloud2, body2, eff2 = _bar()
    job2 = Job(body2, v, end_time=6e-6, effects=[eff2], checkpoint_every=5, checkpoint_dir=str(tmp_path))
    r2 = job2.run(progress=False, resume=True)
    cloud3, body3, eff3 = _bar()
    r3 = Job(body3, v, end_time=6e-6, effects=[eff3]).run(progress=False)
    assert eff2.counts["broken"] > 0
    np.testing.assert_array_equal(eff2.broken, eff3.broken)
    np.testing.assert_array_equal(r2.final.u, r3.final.u)


# -- resets across an open crack ----------------------------------------------------------------

def test_a_cut_reference_of_an_affine_motion_is_the_moved_mesh():
    # Under x = A X + c every sub-cell maps exactly with A, so the nodal domains of the cut
    # reference (cells left out, their sub-cells carried with F = A) are those of the whole mesh
    # at x: volume, centroid and second moment to round-off, also for the particles that keep
    # no cell (the corner particle 0 and the particles of a whole column)
    from spg.geometry.cut import cut_reference

    cloud = spg.ParticleCloud.grid([0.0, 0.0], [1.0, 0.5], (6, 3), cell="quad")
    A = np.array([[1.3, 0.4], [-0.2, 0.9]])
    x = cloud.X @ A.T + np.array([0.3, -0.1])
    whole = spg.ParticleCloud.from_arrays(x, cloud.cells, "quad")
    keep = np.ones(cloud.cells.shape[0], dtype=bool)
    keep[[0, 7, 8]] = False
    keep[np.any(cloud.cells == 6, axis=1)] = False  # the cells of the particle on (1, 0): it keeps none
    F = np.tile(A, (cloud.n, 1, 1))
    cut, carried = cut_reference(cloud, x, keep, F)
    assert np.array_equal(cut.cells, cloud.cells[keep]) and carried.cells == int((~keep).sum())
    scale = whole.volume.max()
    np.testing.assert_allclose(cut.volume, whole.volume, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(cut.centroid, whole.centroid, rtol=0, atol=1e-13)
    np.testing.assert_allclose(cut.second_moment, whole.second_moment, rtol=0, atol=1e-13 * scale)
    # and a second cut reference from this one (carried sub-cells mapped again) stays exact
    B = np.array([[0.8, -0.3], [0.1, 1.1]])
    y = x @ B.T
    keep2 = np.ones(cut.cells.shape[0], dtype=bool)
    keep2[-1] = False
    cut2, carried2 = cut_reference(cut, y, keep2, np.tile(B, (cloud.n, 1, 1)), carried)
    whole2 = spg.ParticleCloud.from_arrays(y, cloud.cells, "quad")
    np.testing.assert_allclose(cut2.volume, whole2.volume, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(cut2.second_moment, whole2.second_moment, rtol=0, atol=1e-13 * scale)
    assert carried2.cells == carried.cells + 1


def test_orphaned_nodes_stay_refused_for_user_input():
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [1.0, 1.0], (2, 2), cell="quad")
    cells = cloud.cells[1:]  # particle 0 is in the first cell only
    with pytest.raises(spg.MeshError, match="particle 0 .* is not referenced by any cell"):
        spg.ParticleCloud.from_arrays(cloud.X, cells, "quad")
    kept = spg.ParticleCloud.from_arrays(cloud.X, cells, "quad", orphans="keep")
    assert kept.volume[0] == 0.0 and np.array_equal(kept.centroid[0], cloud.X[0])
    with pytest.raises(spg.InputError, match="orphans must be"):
        spg.ParticleCloud.from_arrays(cloud.X, cells, "quad", orphans="yes")


@pytest.mark.parametrize("approximation", ["rk", "gmf"])
def test_resets_go_on_after_the_bar_has_separated(approximation):
    # The pulled bar of the tests above, run until its halves are several spacings apart, with a
    # reference reset every 20 steps (and one after every failure check that broke bonds). Each
    # reset after the separation leaves out the source-mesh cells across the crack (a broken or
    # refused vertex pair, or a free mass point among its vertices) and carries their material
    # with their vertices; without that, the cells across the gap are stretched over it and
    # those of the free mass points invert (measured on 360d2ef, the same bar run to 200 us: the
    # RK run stops with J < 0 at 89 us, the GMF run has 3 failed resets and an energy error of
    # 1.3e-5). A particle left without an intact cell is a free mass point too: without that,
    # the GMF momentum drifted by 1.3e-6 of sum m |v| here, far above the bound below.
    cloud, body, eff = _bar(approximation=approximation)
    right = _half(cloud)
    h = L / GRID[0]
    v = np.zeros((cloud.n, 2))
    v[:, 0] = np.where(right, V, -V)
    mass0 = body.mass.copy()
    p0 = mass0 @ v
    end = 1.5e-4  # the halves 2 V end = 6 mm = 2.4 h apart, less the elastic rebound
    seen = []

    def record(j):
        seen.append((j.resets, _cross_pairs(j.body, right), j.monitor.error(), j.body.mass @ j.integ.v,
                     float(np.min(j.body.last["J"]))))

    job = Job(body, v, end_time=end, effects=[eff], reset=ResetTrigger(interval=20), callback=record)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no failed reset, no energy warning
        job.run(progress=False)
    resets = np.array([s[0] for s in seen])
    cross = np.array([s[1] for s in seen])
    sep = int(np.argmax(cross == 0))
    assert cross[sep] == 0 and cross[sep:].max() == 0  # separated, and it stays so
    # every reset after the separation succeeded: none failed, and there were many
    assert job.reset_failures == 0 and eff.counts["failed_resets"] == 0
    assert resets[-1] - resets[sep] >= 10
    # the balance is an identity of the scheme (the work of the same stresses by the trapezoidal
    # rule, a reset's change of the scheme's kinetic energy booked as reset_work): its error is the
    # round-off of a sum of one term per step, each at most eps / MOMENT_RATIO of the scale (the
    # conditioning of a cut point, as for the momentum below)
    steps = len(seen)
    bound = steps * np.finfo(float).eps / MOMENT_RATIO
    assert max(s[2] for s in seen) < bound
    # mass bit for bit; momentum to round-off (the bound of the first pulled-bar test)
    assert np.array_equal(body.mass, mass0)
    P = np.array([s[3] for s in seen])
    assert np.max(np.abs(P - p0)) <= bound * float(mass0 @ np.abs(v[:, 0]))
    # J > 0 at every point of every step (a free mass point's points have J of its last reference)
    assert min(s[4] for s in seen) > 0.0
    x = body.positions(job.integ.d)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(job.fields()["stress"]))
    assert x[right, 0].min() - x[~right, 0].max() > 2 * h
    # the cells left out are those across the crack and no other: read off the shape functions
    # (not the effect's sets), a cell is left out exactly when the approximation no longer couples
    # all its vertices (a vertex pair of which neither particle's points see the other)
    kept = body.cloud.cells
    out = cloud.cells[~np.isin(_cell_keys(cloud.cells), _cell_keys(kept))]
    assert out.shape[0] == eff.counts["cells_out"] > 0
    coupled = _coupled_pairs(body)
    assert _decoupled(out, coupled, cloud.n).all() and not _decoupled(kept, coupled, cloud.n).any()
    # the carried material: the nodal volumes sum to the volume of the material (the mass over
    # the density) within its elastic volume change, below 2 v / c = 6e-3 in this bar (without
    # the carried sub-cells a cell stretched over the gap would add the gap: 2.4 h H, 6 %)
    assert np.all(body.cloud.volume > 0.0)
    vol = float(body.mass.sum()) / RHO
    assert abs(body.cloud.volume.sum() - vol) < 6e-3 * vol


def _cell_keys(cells):
    """One int64 key per cell (its sorted vertex ids), to compare cell lists."""
    s = np.sort(cells, axis=1).astype(np.int64)
    n = int(s.max()) + 1
    k = np.zeros(s.shape[0], dtype=np.int64)
    for c in range(s.shape[1]):
        k = k * n + s[:, c]
    return k


def _coupled_pairs(body):
    """Sorted int64 keys ``min * N + max`` of the (owner, neighbour) pairs of the body's points."""
    p = body.points
    own = p.parent[p.rows()].astype(np.int64)
    nb = p.indices.astype(np.int64)
    return np.unique(np.minimum(own, nb) * p.n_particles + np.maximum(own, nb))


def _decoupled(cells, coupled, n):
    """(E,) bool: cells with a pair of vertices that is not among the ``coupled`` keys."""
    a, b = np.triu_indices(cells.shape[1], 1)
    i, j = cells[:, a].astype(np.int64), cells[:, b].astype(np.int64)
    return (~np.isin(np.minimum(i, j) * n + np.maximum(i, j), coupled)).any(axis=1)


def test_a_point_no_support_covers_takes_its_owner():
    """failure.with_owners: a row without neighbours gets its owner (dx = x_p - X_owner) and is
    marked cut; rows with neighbours keep theirs, in order; no empty row: the same object."""
    from spg.approximation.neighbors import Neighbors
    from spg.explicit.failure import with_owners

    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pts = np.array([[0.1, 0.0], [5.0, 5.0], [0.0, 0.9]])
    nb = Neighbors(np.array([0, 2, 2, 3]), np.array([0, 1, 2]), pts[[0, 0, 2]] - X[[0, 1, 2]])
    out = with_owners(nb, np.array([0, 1, 2]), pts, X)
    assert out.indptr.tolist() == [0, 2, 3, 4]
    assert out.indices.tolist() == [0, 1, 1, 2]
    assert np.allclose(out.dx[2], pts[1] - X[1])
    assert out.cut.tolist() == [False, True, False]
    full = Neighbors(np.array([0, 1, 2, 3]), np.array([0, 1, 2]), pts - X)
    assert with_owners(full, np.array([0, 1, 2]), pts, X) is full
