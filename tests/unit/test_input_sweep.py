"""Property-style sweep of bad arguments (seeded, deterministic).

Starting from a valid call, one argument at a time is replaced by a value drawn at random
from generators of *invalid* values for that argument (wrong type, wrong shape, out of range,
non-finite, meshes with a duplicated / overlapping / inverted cell, ...). The property: every
such call raises ``ValueError`` or ``TypeError`` - and one of spg's own errors (``SPGError``),
so the message is spg's and names the argument - and never returns a result. Each test
collects all violations and reports them with the offending argument and value.
"""
import numpy as np
import pytest

import spg
from spg.statics.boundary import dirichlet_dofs, traction_points
from spg.core.errors import SPGError

CASES = 300  # per target (about 15 s in all)


class _Opaque:
    def __repr__(self):
        return "<opaque object>"


def junk(rng):
    """A value that is no number, array, string of a valid choice or callable."""
    pool = [None, {}, {"a": 1}, _Opaque(), b"bytes", set(), 1 + 2j, [[1, 2], [3]], "", "abc", "1.0"]
    return pool[rng.integers(len(pool))]


def non_finite(rng):
    return [np.nan, np.inf, -np.inf][rng.integers(3)]


def check(call, what, failures):
    try:
        result = call()
    except (ValueError, TypeError) as exc:
        if not isinstance(exc, SPGError):
            failures.append(f"{what}: {type(exc).__name__} not from spg: {exc}")
        return
    except Exception as exc:  # noqa: BLE001 - any other error type violates the property
        failures.append(f"{what}: raised {type(exc).__name__}: {exc}")
        return
    failures.append(f"{what}: accepted, returned {type(result).__name__}")


def report(failures):
    assert not failures, f"{len(failures)} bad inputs not refused cleanly:\n" + "\n".join(failures[:25])


# ---------------------------------------------------------------------------- ParticleCloud.grid
def bad_corner(rng, d):
    k = rng.integers(6)
    if k == 0:
        return list(rng.uniform(-1, 1, rng.choice([1, 4, 5])))  # wrong length
    if k == 1:
        v = list(rng.uniform(-1, 1, d))
        v[rng.integers(d)] = non_finite(rng)
        return v
    if k == 2:
        return [str(x) for x in rng.uniform(0, 1, d)]
    if k == 3:
        return [True] * d
    if k == 4:
        return rng.uniform(0, 1, (d, 2))  # a 2D array
    return junk(rng)


def bad_shape(rng, d):
    k = rng.integers(7)
    s = list(rng.integers(1, 5, d))
    i = rng.integers(d)
    if k == 0:
        s[i] = -int(rng.integers(0, 5))  # zero or negative
    elif k == 1:
        s[i] = float(rng.integers(1, 5)) + rng.choice([0.25, 0.5, 0.75])
    elif k == 2:
        s[i] = non_finite(rng)
    elif k == 3:
        s = [str(v) for v in s]
    elif k == 4:
        s[i] = bool(rng.integers(2))
    elif k == 5:
        s = s + [2] if rng.integers(2) else s[:1]
    else:
        return junk(rng)
    return s


def bad_jitter(rng):
    k = rng.integers(5)
    if k == 0:
        return float(rng.uniform(0.5, 100))
    if k == 1:
        return -float(rng.uniform(1e-6, 10))
    if k == 2:
        return non_finite(rng)
    if k == 3:
        return bool(rng.integers(2))
    return junk(rng) if rng.integers(2) else str(rng.uniform(0, 0.4))


def bad_seed(rng):
    k = rng.integers(4)
    if k == 0:
        return -int(rng.integers(1, 1000))
    if k == 1:
        return float(rng.integers(0, 100)) + 0.5
    if k == 2:
        return "".join(rng.choice(list("abcxyz"), 3))
    return junk(rng) if rng.integers(2) else non_finite(rng)


def bad_periodic(rng):
    pool = ["no", "yes", "True", "", 0, 1, 0.0, 2.5, None, [True], np.array([False])]
    return pool[rng.integers(len(pool))]


def bad_cell(rng, d):
    pool = ["hex", "tet", "Quad", "triangle", "", "q", 3, None, ["quad"]] if d == 2 else \
        ["quad", "tri", "Hex", "tetra", "", 8, None]
    return pool[rng.integers(len(pool))]


def test_grid_sweep():
    rng = np.random.default_rng(20240501)
    failures = []
    for case in range(CASES):
        d = int(rng.integers(2, 4))
        kw = dict(lower=[0.0] * d, upper=[1.0] * d, shape=[2] * d, jitter=0.1, seed=1, periodic=False,
                  cell="quad" if d == 2 else "hex")
        arg = ["lower", "upper", "shape", "jitter", "seed", "periodic", "cell", "upper<lower"][rng.integers(8)]
        if arg in ("lower", "upper"):
            kw[arg] = bad_corner(rng, d)
        elif arg == "upper<lower":
            k = int(rng.integers(d))
            kw["upper"] = list(kw["upper"])
            kw["upper"][k] = float(-rng.uniform(0, 2))
        elif arg == "shape":
            kw["shape"] = bad_shape(rng, d)
        elif arg == "jitter":
            kw["jitter"] = bad_jitter(rng)
        elif arg == "seed":
            kw["seed"] = bad_seed(rng)
        elif arg == "periodic":
            kw["periodic"] = bad_periodic(rng)
        else:
            kw["cell"] = bad_cell(rng, d)
        check(lambda: spg.ParticleCloud.grid(**kw), f"case {case}: grid({arg}={kw.get(arg.split('<')[0])!r})",
              failures)
    report(failures)


# ---------------------------------------------------------------------------- ParticleCloud.from_arrays
def valid_mesh(rng):
    ct = ["tri", "quad", "tet", "hex"][rng.integers(4)]
    d = 2 if ct in ("tri", "quad") else 3
    cloud = spg.ParticleCloud.grid([0.0] * d, [1.0] * d, [2] * d, cell=ct, jitter=0.2, seed=int(rng.integers(100)))
    return cloud.X.copy(), cloud.cells.copy(), ct


def mutate_mesh(rng, X, cells, ct):
    """One invalid change; returns (points, cells, cell_type, description)."""
    N, d = X.shape
    E, nv = cells.shape
    k = int(rng.integers(11))
    e = int(rng.integers(E))
    if k == 0:
        X = X.copy()
        X[rng.integers(N), rng.integers(d)] = non_finite(rng)
        return X, cells, ct, "non-finite coordinate"
    if k == 1:
        c = cells.copy()
        c[e, rng.integers(nv)] = N + int(rng.integers(0, 5)) if rng.integers(2) else -int(rng.integers(1, 5))
        return X, c, ct, "node index out of range"
    if k == 2:
        c = cells.astype(float)
        c[e, rng.integers(nv)] += 0.5
        return X, c, ct, "non-integral node index"
    if k == 3:
        dup = np.roll(cells[e], int(rng.integers(nv))) if ct == "tri" else cells[e]
        return X, np.concatenate([cells, dup[None]]), ct, "duplicated cell"
    if k == 4:  # a translated copy of a cell that overlaps the mesh
        shift = rng.uniform(0.05, 0.15, d) * rng.choice([-1, 1], d)
        Xn = np.concatenate([X, X[cells[e]] + shift])
        cn = np.concatenate([cells, (N + np.arange(nv))[None]])
        return Xn, cn, ct, "overlapping copy of a cell"
    if k == 5:
        from spg.geometry import dualcell as _dualcell

        c = cells.copy()
        c[e] = c[e][_dualcell.FLIP[ct]]
        return X, c, ct, "one inverted cell"
    if k == 6:
        X = X.copy()
        a, b = cells[e, 0], cells[e, 1]
        X[b] = X[a]
        return X, cells, ct, "coincident nodes"
    if k == 7:
        return X, cells, ["triangle", "quadrilateral", "", "TRI", 3, None][rng.integers(6)], "bad cell type"
    if k == 8:
        other = {"tri": "quad", "quad": "tri", "tet": "hex", "hex": "tet"}[ct]
        return X, cells, other, "cell type of the wrong arity"
    if k == 9:
        return np.concatenate([X, rng.uniform(2, 3, (1, d))]), cells, ct, "orphan node"
    return (X.astype(str) if rng.integers(2) else junk(rng)), cells, ct, "non-numeric points"


def test_from_arrays_sweep():
    rng = np.random.default_rng(7)
    failures = []
    for case in range(CASES):
        X, cells, ct = valid_mesh(rng)
        Xb, cb, ctb, what = mutate_mesh(rng, X, cells, ct)
        check(lambda: spg.ParticleCloud.from_arrays(Xb, cb, ctb), f"case {case}: {ct} mesh, {what}", failures)
    report(failures)


# ---------------------------------------------------------------------------- Dirichlet / Traction
CLOUD = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (3, 3))


def left(X):
    return X[:, 0] == 0.0


def right(x):
    return np.isclose(x[:, 0], 1.0)


def bad_where(rng, n):
    k = rng.integers(6)
    if k == 0:
        return np.ones(n + int(rng.integers(1, 4)), bool)  # wrong length mask
    if k == 1:
        return lambda X: X[:, 0]  # floats, not booleans
    if k == 2:
        return lambda X: np.ones(len(X) - 1, bool)
    if k == 3:
        return int(rng.integers(0, 10))
    if k == 4:
        return np.arange(n)  # an index array, not a mask
    return junk(rng)


def bad_value(rng, d, n_sel, traction=False):
    k = rng.integers(7)
    if k == 0:
        return list(rng.uniform(-1, 1, int(rng.choice([d + 1, d + 2]))))
    if k == 1:
        v = list(rng.uniform(-1, 1, d))
        v[rng.integers(d)] = non_finite(rng)
        return v
    if k == 2:
        return "zero" if rng.integers(2) else ["1", "2"]
    if k == 3:
        return lambda *a: np.ones((3, 3, 3))
    if k == 4:
        return lambda *a: np.full((len(a[0]), d), np.nan)
    if k == 5 and traction:
        return float(rng.uniform(-5, 5))  # a scalar traction
    if k == 5:
        return rng.uniform(0, 1, (2, 2, 2))
    return lambda *a: None


def bad_components(rng):
    k = rng.integers(7)
    if k == 0:
        return [bool(rng.integers(2)), bool(rng.integers(2))]
    if k == 1:
        return [float(rng.uniform(0.01, 0.99)) + int(rng.integers(0, 2))]
    if k == 2:
        return [int(rng.integers(3, 10))] if rng.integers(2) else [-int(rng.integers(1, 5))]
    if k == 3:
        return "".join(rng.choice(list("abcqw"), int(rng.integers(1, 3))))
    if k == 4:
        return [[0, 1]]
    if k == 5:
        return []
    return [2]  # z in a 2D cloud


def test_dirichlet_sweep():
    rng = np.random.default_rng(11)
    failures = []
    for case in range(CASES):
        arg = ["where", "value", "components"][rng.integers(3)]
        kw = dict(where=left, value=0.0, components=None)
        if arg == "where":
            kw["where"] = bad_where(rng, CLOUD.n)
        elif arg == "value":
            kw["value"] = bad_value(rng, 2, 4)
        else:
            kw["components"] = bad_components(rng)

        def call():
            return dirichlet_dofs(CLOUD, [spg.Dirichlet(**kw)], "gmf")

        check(call, f"case {case}: Dirichlet({arg}={kw[arg]!r})", failures)
    report(failures)


def test_traction_sweep():
    rng = np.random.default_rng(13)
    failures = []
    for case in range(CASES):
        arg = ["where", "value", "arity"][rng.integers(3)]
        kw = dict(where=right, value=(1.0, 0.0))
        if arg == "where":
            kw["where"] = bad_where(rng, CLOUD.facets.count)
        elif arg == "value":
            kw["value"] = bad_value(rng, 2, 6, traction=True)
        else:
            kw["value"] = [lambda: 1.0, lambda a, b, c: 1.0, lambda *, x: x][rng.integers(3)]

        def call():
            return traction_points(CLOUD, [spg.Traction(**kw)])

        check(call, f"case {case}: Traction({arg}={kw.get(arg, kw['value'])!r})", failures)
    report(failures)


# ---------------------------------------------------------------------------- LinearModel.solve
@pytest.fixture(scope="module")
def model():
    m = spg.LinearModel(CLOUD, spg.LinearElastic(1.0, 0.3, plane="strain"))
    m.stiffness()
    return m


def test_solve_sweep(model):
    rng = np.random.default_rng(17)
    failures = []
    good_d = [spg.Dirichlet(left, 0.0)]
    good_t = [spg.Traction(right, (1.0, 0.0))]
    for case in range(CASES // 2):
        arg = ["solver", "tol", "dirichlet", "traction", "body_force"][rng.integers(5)]
        kw = dict(dirichlet=good_d, traction=good_t, solver="direct", tol=1e-10)
        if arg == "solver":
            kw["solver"] = ["lu", "AMG", "", "cg", 1, None][rng.integers(6)]
        elif arg == "tol":
            kw["tol"] = [float(rng.uniform(1, 100)), -float(rng.uniform(0, 1)), 0.0, non_finite(rng), "1e-8",
                         None, True][rng.integers(7)]
            kw["solver"] = ["direct", "amg", "auto"][rng.integers(3)]
        elif arg == "dirichlet":  # (non-iterable values: see test_solve_non_iterable_conditions)
            kw["dirichlet"] = [[good_t[0]], ["left"], [None], "left", [good_d[0], 1.0]][rng.integers(5)]
        elif arg == "traction":
            kw["traction"] = [[good_d[0]], [(1.0, 0.0)], "right", [None]][rng.integers(4)]
        else:
            bad = non_finite(rng)
            kw["body_force"] = lambda x, b=bad: np.full(x.shape, b)
        check(lambda: model.solve(**kw), f"case {case}: solve({arg}={kw.get(arg)!r})", failures)
    report(failures)


def test_dilation_sweep():
    rng = np.random.default_rng(19)
    failures = []
    mat = spg.LinearElastic(1.0, 0.3, plane="strain")
    for case in range(CASES // 2):
        k = rng.integers(5)
        dil = [float(rng.uniform(-5, 0.999)), float(rng.uniform(7.8, 1e4)), non_finite(rng),
               list(rng.uniform(1.2, 2, int(rng.choice([1, 3, 4])))), junk(rng)][k]
        check(lambda: spg.LinearModel(CLOUD, mat, dilation=dil), f"case {case}: dilation={dil!r}", failures)
    report(failures)


def test_solve_non_iterable_conditions(model):
    failures = []
    for kw in (dict(dirichlet=3), dict(dirichlet=[spg.Dirichlet(left, 0.0)], traction=2.0)):
        check(lambda: model.solve(**kw), f"solve({kw!r})", failures)
    report(failures)
