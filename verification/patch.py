"""Linear patch tests of the SPG statics code (docs/method.md section 10).

An affine field ``u(X) = a + B X`` with a general, non-symmetric ``B`` (2D: 6 parameters,
3D: 12) is an exact solution of linear elasticity without body force. A linearly consistent
Galerkin method reproduces it to round-off if and only if its integration rule satisfies the
first-order integration constraint ``sum_I V_I grad Psi_J(x_I) = int_Gamma Psi_J n`` (the
stabilisation term of the multiple-nodal-stress-point scheme vanishes on affine fields, so
only the nodal term matters, docs/method.md section 4; the constraint is that of Chen, Wu, Yoon,
You 2001). Two versions:

* ``dirichlet``: the exact field is prescribed on every boundary particle (GMF weak Kronecker
  property: exact on faces of the convex hull);
* ``traction``: the constant stress ``sigma = C : sym(B)`` is applied as the traction
  ``sigma n`` on every boundary facet and the rigid-body modes are removed by prescribing the
  exact field at 3 (2D) / 6 (3D) DOFs of extreme (hence convex-hull) particles.

Particle sets: uniform grids, interior jitter 0.2 h and 0.45 h (three seeds each), geometric
grading (largest / smallest cell = 4 on every axis), tri/quad (2D) and tet/hex (3D) source
cells, and curved bodies (disk, graded quarter annulus, tetrahedral ball). Schemes: DNI,
SPG (MNSP), each with and without VCI (Chen, Hillman & Rueter 2013; docs/method.md section 6).

Measured per case: the max nodal-coefficient error and the max error at 200 random interior
points, both relative to ``max |u|`` over the particles, the max gradient error at the same
points relative to ``max |B|``, and the first-order integration-constraint defect of the
uncorrected nodal rule (a property of the particle set, see :func:`constraint_defect`).

Run:  python -m verification --study patch [--quick]     (writes reports/patch/)
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pandas as pd

from .common import begin_study, cached, markdown_table, new_figure, save_figure, write_csv, write_markdown

STUDY = "patch"
SCHEMES = ("scni", "dni", "spg", "dni+vci", "spg+vci")
GRID_SETS = ("uniform", "jitter0.2", "jitter0.45", "graded")
CURVED_SETS = ("disk", "annulus", "ball", "ball2", "beams")
#: scikit-fem's example mesh (BSD-3-Clause, tests/data/meshes/LICENSE-scikit-fem): a non-convex tetrahedral body
BEAMS_MESH = "tests/data/meshes/beams.msh"
CELLS = {2: ("quad", "tri"), 3: ("hex", "tet")}
SEEDS = (0, 1, 2)
GRADING_RATIO = 4.0  # largest / smallest cell on every axis of the "graded" set
N_POINTS = 200
# Pass criterion: round-off (~1e-12 relative); we flag a case as passing at 1e-10.
PASS_TOL = 1e-10
E, NU = 1.0, 0.3
DILATION = 1.5


# -- inputs -----------------------------------------------------------------------------------

def material(dim: int):
    """Linear elastic material (E = 1, nu = 0.3; plane stress in 2D)."""
    import spg

    return spg.LinearElastic(E, NU, plane="stress" if dim == 2 else None)


def affine_field(dim: int, seed: int = 11):
    """A general affine displacement ``u = a + B X``.

    Parameters
    ----------
    dim : int
        2 or 3.
    seed : int
        Seed of the random draw of ``a`` and ``B``.

    Returns
    -------
    a : (dim,) ndarray
    B : (dim, dim) ndarray
        Non-symmetric (a rotation part is present), all entries non-zero.
    """
    rng = np.random.default_rng(seed)
    B = rng.uniform(0.2, 1.0, (dim, dim)) * rng.choice([-1.0, 1.0], (dim, dim)) * 1e-2
    a = rng.uniform(-1.0, 1.0, dim) * 1e-2
    assert np.abs(B - B.T).max() > 1e-4  # general, non-symmetric
    return a, B


def constant_stress(mat, dim: int, B: np.ndarray) -> np.ndarray:
    """Cauchy stress tensor (dim, dim) ``C : sym(B)`` of the affine field."""
    from spg.statics.model import tensor_to_voigt_strain, voigt_to_tensor

    eps = 0.5 * (B + B.T)
    return voigt_to_tensor(tensor_to_voigt_strain(eps[None]) @ mat.elasticity(dim).T, dim)[0]


def graded_axis(n: int, ratio: float = GRADING_RATIO) -> np.ndarray:
    """Node coordinates on [0, 1] with ``n`` cells growing geometrically (last / first = ratio)."""
    q = ratio ** (1.0 / max(n - 1, 1))
    steps = q ** np.arange(n)
    return np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()


def _positively_oriented(p: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, int]:
    """Simplex connectivity (E, d+1) with the first two vertices of every negatively oriented
    cell swapped, and the number of swapped cells. ``p`` is (N, d)."""
    t = t.copy()
    x = p[t]  # (E, d+1, d)
    vol = np.linalg.det(x[:, 1:, :] - x[:, :1, :])
    neg = vol < 0
    t[neg, 0], t[neg, 1] = t[neg, 1].copy(), t[neg, 0].copy()
    return t, int(neg.sum())


def _from_simplex_mesh(mesh, name: str):
    """``ParticleCloud.from_mesh`` of a scikit-fem simplex mesh. If it is rejected for mixed cell
    orientation (scikit-fem sorts the vertex indices of each cell, which does not preserve the
    orientation), re-orient the cells and build the cloud with ``from_arrays``; the returned
    note says so."""
    import spg

    try:
        return spg.ParticleCloud.from_mesh(mesh), ""
    except spg.InvertedCellError:
        p = np.ascontiguousarray(mesh.p.T)
        t, count = _positively_oriented(p, np.ascontiguousarray(mesh.t.T))
        cell = {2: "tri", 3: "tet"}[p.shape[1]]
        return (spg.ParticleCloud.from_arrays(p, t, cell),
                f"{name}: ParticleCloud.from_mesh rejects it ({exc}); {count} of {t.shape[0]} cells "
                "re-oriented (two vertices swapped) and the cloud built with from_arrays")


def make_cloud(dim: int, particle_set: str, cell: str, n: int, seed: int = 0):
    """The particle cloud of one case.

    Parameters
    ----------
    dim : int
        2 or 3.
    particle_set : str
        "uniform", "jitter0.2", "jitter0.45", "graded" (unit box, ``n`` cells per axis) or a
        curved body: "disk" (``skfem.MeshTri.init_circle(3)``), "annulus" (graded quarter
        annulus ``references.cylinder.annulus_mesh(8, 12, grading=3.0)``), "ball"
        (``skfem.MeshTet.init_ball(nrefs=1)``, 25 particles of which 7 interior), "ball2"
        (``nrefs=2``, 129 particles), "beams" (scikit-fem's non-convex ``beams.msh``, 289
        particles, tets); ``n`` is ignored for curved bodies.
    cell : str
        Source cell type ("tri", "quad", "tet", "hex").
    n : int
        Cells per axis of the box sets.
    seed : int
        Jitter seed.

    Returns
    -------
    cloud : spg.ParticleCloud
    note : str
        "" or a remark on how the cloud was built (e.g. re-oriented source mesh).

    Raises
    ------
    ValueError
        The cloud cannot be constructed (e.g. a jitter that keeps inverting cells).
    """
    import skfem
    import spg

    box = ((0.0,) * dim, (1.0,) * dim, (n,) * dim)
    if particle_set == "uniform":
        return spg.ParticleCloud.grid(*box, cell=cell), ""
    if particle_set.startswith("jitter"):
        return spg.ParticleCloud.grid(*box, jitter=float(particle_set[6:]), seed=seed, cell=cell), ""
    if particle_set == "graded":
        return spg.ParticleCloud.from_axes([graded_axis(n)] * dim, cell=cell), ""
    if particle_set == "disk":
        return _from_simplex_mesh(skfem.MeshTri.init_circle(3), "MeshTri.init_circle(3)")
    if particle_set == "annulus":
        from references.cylinder import annulus_mesh

        return spg.ParticleCloud.from_mesh(annulus_mesh(8, 12, grading=3.0, cell=cell)), ""
    if particle_set == "beams":
        import meshio
        from pathlib import Path

        return spg.ParticleCloud.from_mesh(meshio.read(Path(__file__).resolve().parents[1] / BEAMS_MESH)), ""
    if particle_set in ("ball", "ball2"):
        nrefs = 1 if particle_set == "ball" else 2
        return _from_simplex_mesh(skfem.MeshTet.init_ball(nrefs=nrefs), f"MeshTet.init_ball(nrefs={nrefs})")
    raise ValueError(f"unknown particle set {particle_set!r}")


def interior_points(cloud, count: int = N_POINTS, seed: int = 5) -> np.ndarray:
    """Random points strictly inside the body: a random convex combination of the vertices of a
    random source cell, pulled 10 % towards the cell's vertex mean (so no point is on a facet)."""
    rng = np.random.default_rng(seed)
    cells = cloud.cells[rng.integers(0, cloud.cells.shape[0], count)]
    verts = cloud.X[cells]  # (P, nv, d)
    w = rng.dirichlet(np.ones(cells.shape[1]), count)
    p = np.einsum("pv,pvd->pd", w, verts)
    return 0.9 * p + 0.1 * verts.mean(axis=1)


def hull_pins(cloud, u):
    """Dirichlet data u on d(d+1)/2 DOFs of extreme particles that remove the rigid modes.

    P0 and P1 are the particles of minimum and maximum coordinate along the longest axis of
    the body (extreme points of the particle set are vertices of its convex hull): P0 gets
    all components, P1 the components normal to that axis. In 3D the remaining rotation
    about the line P0-P1 is removed at the boundary particle P2 farthest from that line, in
    the component of largest magnitude of ``(P1 - P0) x (P2 - P0)``. Long lever arms keep the
    pinned system well conditioned (on beams.msh, 0.1 x 2.4 x 1, pins along x alone amplified
    round-off to 4e-10).
    """
    import spg

    X, d = cloud.X, cloud.dim
    b = cloud.boundary_particles
    a0 = int(np.argmax(X.max(axis=0) - X.min(axis=0)))
    p0, p1 = b[np.argmin(X[b, a0])], b[np.argmax(X[b, a0])]
    picks = [(p0, list(range(d))), (p1, [k for k in range(d) if k != a0])]
    if d == 3:
        e = (X[p1] - X[p0]) / np.linalg.norm(X[p1] - X[p0])
        r = X[b] - X[p0]
        p2 = b[np.argmax(np.linalg.norm(r - np.outer(r @ e, e), axis=1))]
        picks.append((p2, [int(np.argmax(np.abs(np.cross(X[p1] - X[p0], X[p2] - X[p0]))))]))

    def select(i):
        return lambda Y: np.arange(len(Y)) == i

    return [spg.Dirichlet(select(i), u, components=c) for i, c in picks]


def constraint_defect(model, equations=None) -> float:
    """First-order integration-constraint defect of the *uncorrected* rule (trial gradients).

    ``max_J |sum_c w_c grad Psi_J(x_c) - int_Gamma Psi_J n| / mean(V)^((d-1)/d)`` over the
    particles ``J`` in ``equations`` (default all): the test functions whose equations are solved.
    Zero (to round-off) iff nodal integration passes the linear patch test for every affine
    field. The stabilisation term of SPG vanishes on affine fields, so the same number applies
    to DNI and SPG.

    Parameters
    ----------
    model : spg.LinearModel
    equations : (m,) int array or None
        Particles whose test functions enter the solved equations.
    """
    from spg.integration.diagnostics import constraint_residual

    d = model.cloud.dim
    # the uncorrected rule: trial gradients (VCI corrects only the test gradients)
    defect, _ = constraint_residual(model.discretization, "trial")
    if equations is not None:
        defect = defect[equations]
    scale = model.cloud.volume.mean() ** ((d - 1) / d)
    return float(np.abs(defect).max() / scale)


# -- one case ---------------------------------------------------------------------------------

def run_case(dim: int, version: str, particle_set: str, cell: str, scheme: str, n: int,
             seed: int = 0, n_points: int = N_POINTS, dilation: float = DILATION, essential: str = "auto") -> dict:
    """Run one patch test.

    Parameters
    ----------
    dim : int
        2 or 3.
    version : {"dirichlet", "traction"}
    particle_set, cell, n, seed
        See :func:`make_cloud`.
    scheme : {"scni", "dni", "spg", "dni+vci", "spg+vci"}
    n_points : int
        Random interior evaluation points.
    dilation : float
        Normalised kernel support.
    essential : {"auto", "strong"}
        Imposition of the Dirichlet data (:class:`spg.Options`): "strong" puts it on the
        coefficients only, which is exact on convex faces but not on concave ones.

    Returns
    -------
    dict
        ``status`` ("ok", "cloud not constructible: ..." or "failed: ..."), ``particles``,
        ``err_nodal``, ``err_points`` (relative to max |u|), ``err_grad`` (relative to max |B|),
        ``defect`` (:func:`constraint_defect`), ``note``.
    """
    import spg

    out = {"status": "ok", "particles": np.nan, "err_nodal": np.nan, "err_points": np.nan,
           "err_grad": np.nan, "defect": np.nan, "note": ""}
    try:
        cloud, out["note"] = make_cloud(dim, particle_set, cell, n, seed)
    except spg.SPGError as exc:
        out["status"] = f"cloud not constructible: {exc}"
        return out
    out["particles"] = cloud.n
    a, B = affine_field(dim)

    def u(X):
        return a + X @ B.T

    mat = material(dim)
    integration, _, vci = scheme.partition("+")
    model = spg.LinearModel(cloud, mat, integration=integration, vci=bool(vci), dilation=dilation,
                            essential=essential)
    if version == "dirichlet":
        mask = np.zeros(cloud.n, dtype=bool)
        mask[cloud.boundary_particles] = True
        kwargs = {"dirichlet": [spg.Dirichlet(lambda X: mask, u)]}
        equations = np.flatnonzero(~mask)  # interior particles: the free DOFs
    elif version == "traction":
        sigma = constant_stress(mat, dim, B)
        kwargs = {"dirichlet": hull_pins(cloud, u),
                  "traction": [spg.Traction(lambda x: np.ones(len(x), dtype=bool), lambda x, nrm: nrm @ sigma.T)]}
        equations = None  # every particle has free DOFs (up to the d(d+1)/2 pinned ones)
    else:
        raise ValueError(f"unknown version {version!r}")
    try:
        sol = model.solve(solver="direct", **kwargs)
        pts = interior_points(cloud, n_points)
        scale = np.abs(u(cloud.X)).max()
        out["err_nodal"] = float(np.abs(sol.coefficients - u(cloud.X)).max() / scale)
        sf = model.evaluate(pts, gradients=True)  # interior points: no facet normals needed
        out["err_points"] = float(np.abs(sf.interpolate(sol.coefficients) - u(pts)).max() / scale)
        out["err_grad"] = float(np.abs(sf.gradient(sol.coefficients) - B).max() / np.abs(B).max())
        out["defect"] = constraint_defect(model, equations)
    except (ValueError, np.linalg.LinAlgError, RuntimeError) as exc:
        out["status"] = f"failed: {type(exc).__name__}: {exc}"
    return out


@contextmanager
def numba_threads(count: int = 1):
    """Temporarily set the numba thread count (restored on exit).

    The patch-test models are tiny (<= a few hundred particles); on a loaded machine each
    parallel numba kernel launch was measured to cost ~0.1 s of OpenMP thread wake-up with
    2 threads versus ~1e-4 s with one, so the study runs its cases single-threaded. Results do
    not depend on the thread count.
    """
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(old)


# -- the study --------------------------------------------------------------------------------

def box_cells(quick: bool = False) -> dict[int, int]:
    """Cells per axis of the box particle sets, per dimension."""
    return {2: 6, 3: 3} if quick else {2: 12, 3: 5}


def level_summary(quick: bool = False) -> str:
    """The case sizes of a run, for the provenance line of the report."""
    n = box_cells(quick)
    return (f"box sets {n[2]}x{n[2]} (2D) and {n[3]}x{n[3]}x{n[3]} (3D) cells, {len(SEEDS)} seeds per jitter "
            f"set, fixed curved meshes (disk, annulus, ball, ball2, beams.msh)")


#: curved bodies and both versions; the annulus (concave inner arc) and beams.msh are not convex
CURVED = [(2, "dirichlet", "disk", "tri"), (2, "dirichlet", "annulus", "quad"), (2, "traction", "annulus", "quad"),
          (3, "dirichlet", "ball", "tet"), (3, "traction", "ball", "tet"),
          (3, "dirichlet", "ball2", "tet"), (3, "traction", "ball2", "tet"),
          (3, "dirichlet", "beams", "tet"), (3, "traction", "beams", "tet")]
CONCAVE_DIRICHLET = [(2, "dirichlet", "annulus", "quad"), (3, "dirichlet", "beams", "tet")]


def case_list(quick: bool = False) -> list[dict]:
    """All case parameters (dim, version, set, cell, seed, n, scheme)."""
    sizes = box_cells(quick)
    cases = []
    for dim in (2, 3):
        for version in ("dirichlet", "traction"):
            for pset in GRID_SETS:
                for cell in CELLS[dim]:
                    for seed in (SEEDS if pset.startswith("jitter") else (0,)):
                        cases += [dict(dim=dim, version=version, particle_set=pset, cell=cell, seed=seed,
                                       n=sizes[dim], scheme=s) for s in SCHEMES]
    for dim, version, pset, cell in CURVED:
        cases += [dict(dim=dim, version=version, particle_set=pset, cell=cell, seed=0, n=0, scheme=s)
                  for s in SCHEMES]
    # the same concave Dirichlet cases with the data on coefficients only (the pre-Nitsche behaviour)
    for dim, version, pset, cell in CONCAVE_DIRICHLET:
        cases += [dict(dim=dim, version=version, particle_set=pset, cell=cell, seed=0, n=0, scheme=s,
                       essential="strong") for s in SCHEMES]
    return cases


def case_result(params: dict) -> dict:
    """One cached case of :func:`case_list`."""
    return cached(STUDY, {"study": STUDY, **params, "dilation": DILATION, "n_points": N_POINTS},
                  lambda: run_case(**params))


def case_calls(quick: bool = False) -> list:
    """Every case as a call for verification.parallel."""
    return [(case_result, (params,), {}) for params in case_list(quick)]


def _run_cases(cases: list[dict], progress) -> list[dict]:
    rows = []
    for k, params in enumerate(cases):
        label = (f"{params['dim']}D {params['version']} {params['particle_set']}/{params['cell']} "
                 f"seed {params['seed']} {params['scheme']}")
        res = case_result(params)
        progress(f"patch [{k + 1}/{len(cases)}] {label}: nodal {res['err_nodal']:.3g} points "
                 f"{res['err_points']:.3g} grad {res['err_grad']:.3g} ({res['status'][:60]})")
        rows.append(res)
    return rows


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    """Run every case (cached), write reports/patch/{patch.csv, patch.md, patch.png}.

    Parameters
    ----------
    quick : bool
        6x6 / 3x3x3 box sets instead of 12x12 / 5x5x5.
    progress : callable
        Receives one line per case.

    Returns
    -------
    pandas.DataFrame
        One row per case.
    """
    begin_study(STUDY, quick, level_summary(quick))
    with numba_threads(1):
        rows = _run_cases(case_list(quick), progress)
    df = pd.DataFrame(rows)
    if "essential" not in df:
        df["essential"] = "auto"
    df["essential"] = df["essential"].fillna("auto")
    df["err_max"] = df[["err_nodal", "err_points"]].max(axis=1, skipna=False)
    df["passes"] = (df["err_max"] <= PASS_TOL) & (df["status"] == "ok")
    cols = ["dim", "version", "particle_set", "cell", "seed", "n", "particles", "scheme", "essential", "err_nodal",
            "err_points", "err_grad", "err_max", "passes", "defect", "status", "note"]
    df = df[cols]
    write_csv(df, STUDY, "patch.csv", index=False)
    strong = df[df.essential == "strong"]
    df = df[df.essential == "auto"]
    _plot(df)
    _report(df, quick, strong)
    return df


def pivot(df: pd.DataFrame, dim: int, version: str, value: str = "err_max") -> pd.DataFrame:
    """Rows set/cell, columns scheme, the max over seeds of ``value``."""
    sub = df[(df.dim == dim) & (df.version == version)].copy()
    sub["set/cell"] = sub["particle_set"] + "/" + sub["cell"]
    order = [f"{s}/{c}" for s in GRID_SETS + CURVED_SETS for c in CELLS[dim]]
    tab = sub.pivot_table(index="set/cell", columns="scheme", values=value, aggfunc="max", dropna=False)
    return tab.reindex(index=[o for o in order if o in tab.index], columns=list(SCHEMES))


def _plot(df: pd.DataFrame) -> None:
    import matplotlib.colors as mcolors

    fig, axes = new_figure(ncols=4, width=4.2, height=5.2)
    fig.subplots_adjust(wspace=0.75, left=0.08, right=0.88, bottom=0.15, top=0.88)
    im = None
    for ax, (dim, version) in zip(axes, [(2, "dirichlet"), (2, "traction"), (3, "dirichlet"), (3, "traction")]):
        tab = pivot(df, dim, version)
        val = np.log10(np.clip(tab.to_numpy(dtype=float), 1e-17, None))
        im = ax.imshow(val, cmap="viridis", norm=mcolors.Normalize(-16, 0), aspect="auto")
        for i in range(val.shape[0]):
            for j in range(val.shape[1]):
                txt = "n/a" if not np.isfinite(val[i, j]) else str(int(np.round(val[i, j])) + 0)
                ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                        color="white" if np.isfinite(val[i, j]) and val[i, j] < -8 else "black")
        ax.set_xticks(range(len(SCHEMES)), SCHEMES, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(tab.index)), tab.index, fontsize=8)
        ax.set_title(f"{dim}D {version}", fontsize=9)
    fig.colorbar(im, cax=fig.add_axes([0.91, 0.2, 0.012, 0.6]), label="log10 max relative error (max over seeds)")
    fig.suptitle("Linear patch test: log10 of max(nodal, point) error relative to max|u|", fontsize=10)
    save_figure(fig, STUDY, "patch.png", tight_layout=False, bbox_inches="tight")


def _fmt(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.1e}"


def _concave_table(df: pd.DataFrame, strong: pd.DataFrame) -> str:
    """Concave Dirichlet cases: data on coefficients only against the default (Nitsche where needed)."""
    rows = []
    for dim, version, pset, cell in CONCAVE_DIRICHLET:
        for scheme in SCHEMES:
            pick = lambda t: t[(t.dim == dim) & (t.version == version) & (t.particle_set == pset)  # noqa: E731
                               & (t.cell == cell) & (t.scheme == scheme)]
            a, b = pick(strong), pick(df)
            if len(a) and len(b):
                rows.append({"body": f"{dim}D {pset}/{cell}", "scheme": scheme,
                             "coefficients only": _fmt(a.err_max.max()), "default (auto)": _fmt(b.err_max.max())})
    return markdown_table(pd.DataFrame(rows), floatfmt="s", index=False) if rows else ""


def _report(df: pd.DataFrame, quick: bool, strong: pd.DataFrame | None = None) -> None:
    n = box_cells(quick)
    sizes = f"{n[2]}x{n[2]} / {n[3]}x{n[3]}x{n[3]}"
    ok = df[df.status == "ok"]
    tets = df[(df.cell == "tet") & (df.particle_set == "jitter0.45")]
    unbuilt = tets[tets.status.str.startswith("cloud not constructible")]
    tet_note = ("The tet grid at jitter 0.45 was constructible for every seed at these sizes "
                "(ParticleCloud.grid redraws the nodes of inverted or flat cells, so the offsets are "
                "not exactly uniform there)." if len(unbuilt) == 0 else
                f"The tet grid at jitter 0.45 was not constructible for seeds "
                f"{sorted(set(unbuilt.seed))} (see 'Cases not run').")
    body = [
        "Linear patch test (docs/method.md section 10). The affine field u = a + B X (general "
        "non-symmetric B) is an exact elasticity solution; a linearly consistent Galerkin method "
        "reproduces it to round-off iff its integration satisfies the first-order integration "
        "constraint. *dirichlet*: the exact field on every boundary particle. *traction*: the "
        "constant stress C:sym(B) as traction on every boundary facet, rigid modes removed by "
        "prescribing the exact field at 3 (2D) / 6 (3D) DOFs of extreme particles. "
        f"Box sets on the unit square/cube with {sizes} cells; jitter sets: 3 seeds each "
        f"(tables show the max over seeds); graded: geometric spacing, largest/smallest cell = "
        f"{GRADING_RATIO:g} on every axis. Curved: disk (MeshTri.init_circle(3), dirichlet), graded "
        "quarter annulus (annulus_mesh(8, 12, grading=3.0), both versions; the inner arc is concave), "
        "tetrahedral balls (MeshTet.init_ball(nrefs=1): "
        "25 particles, 7 interior; 'ball2': nrefs=2, 129 particles; both versions; the polyhedral hull "
        "is convex), and scikit-fem's non-convex beams.msh (289 particles, both versions). " + tet_note + f" GMF approximation, dilation {DILATION}, E = 1, nu = 0.3 (plane stress in 2D). "
        f"Errors are relative to max|u| over the particles; 'passes' means max(nodal, point) error "
        f"<= {PASS_TOL:g}.",
    ]
    # summary sentences, generated from the measured numbers
    vci = ok[ok.scheme.str.endswith("+vci")]
    plain = ok[~ok.scheme.str.endswith("+vci")]
    lines = [f"**Summary.** With VCI (dni+vci, spg+vci) {int(vci.passes.sum())} of {len(vci)} cases pass to "
             f"round-off (largest displacement error {_fmt(vci.err_max.max())}, largest gradient error "
             f"{_fmt(vci.err_grad.max())}), on every particle set, cell type and curved body, in both versions."]
    for version in ("dirichlet", "traction"):
        p = plain[plain.version == version]
        sets = sorted({f"{r.dim}D {r.particle_set}/{r.cell}" for r in p[p.passes].itertuples()})
        lines.append(f"- Uncorrected schemes, {version} version: pass to round-off on "
                     f"{', '.join(sets) if sets else 'no particle set'}"
                     + ("" if version == "dirichlet" else
                        " (the nodal points of boundary particles sit at their dual-cell centroids, so "
                        "the constraint fails at the boundary even on uniform grids)") + ".")
        uni = p[(p.particle_set == "uniform") & ~p.passes]
        if len(uni):
            lines.append("  Failing uniform sets: " + ", ".join(
                f"{r.dim}D {r.cell} {r.scheme} {_fmt(r.err_max)}" for r in uni.itertuples()) + ".")
        ir = p[p.particle_set != "uniform"]
        for scheme in ("dni", "spg"):
            q = ir[ir.scheme == scheme]
            if len(q):
                lines.append(f"  {scheme} on the irregular sets (jitter, graded, curved): max error "
                             f"{_fmt(q.err_max.min())} .. {_fmt(q.err_max.max())} (median {_fmt(q.err_max.median())}), "
                             f"gradient error {_fmt(q.err_grad.min())} .. {_fmt(q.err_grad.max())}.")
    body.append("\n".join(lines))
    if strong is not None and len(strong):
        body.append("## Dirichlet data on concave faces\n\nOn a concave face the convex approximation does "
                    "not interpolate (interior particles' functions do not vanish there), so data put on the "
                    "boundary coefficients alone is wrong along the face. The default (`essential='auto'`, "
                    "spg.statics.nitsche) keeps coefficient imposition where it is exact and uses Nitsche's method on "
                    "the other Dirichlet facets, with the penalty from a local eigenvalue bound. Max relative "
                    "error of the dirichlet version:\n\n" + _concave_table(df, strong))
    bad = df[df.status != "ok"]
    if len(bad):
        body.append("**Cases not run:**\n\n" + "\n".join(
            f"- {r.dim}D {r.version} {r.particle_set}/{r.cell} seed {r.seed} {r.scheme}: {r.status}"
            for r in bad.itertuples()))
    notes = sorted(set(n for n in df.note if isinstance(n, str) and n))
    if notes:
        body.append("**Notes:**\n\n" + "\n".join(f"- {n}" for n in notes)
                    + "\n\nscikit-fem does not keep one orientation for simplices (MeshTri sorts the vertex "
                    "indices of each cell), and ParticleCloud.from_mesh rejects meshes of mixed orientation; "
                    "the re-orientation above is a workaround in this study only (same nodes, same cells).")
    for dim in (2, 3):
        for version in ("dirichlet", "traction"):
            tab = pivot(df, dim, version)
            body.append(f"## {dim}D, {version} version: max relative error (max over seeds)\n\n"
                        + markdown_table(tab.map(_fmt), floatfmt="s"))
            gtab = pivot(df, dim, version, "err_grad")
            body.append(f"{dim}D {version}: max relative gradient error at the interior points\n\n"
                        + markdown_table(gtab.map(_fmt), floatfmt="s"))
    dni = ok[ok.scheme == "dni"].assign(key=lambda t: t.dim.astype(str) + "D " + t.particle_set + "/" + t.cell)
    dtab = dni.pivot_table(index="key", columns="version", values="defect", aggfunc="max")
    body.append("## Integration-constraint defect\n\nmax_J |sum_I V_I grad Psi_J(x_I) - int_Gamma Psi_J n| / "
                "mean(V)^((d-1)/d) of the uncorrected nodal rule over the particles J whose equations are "
                "solved (dirichlet: interior particles; traction: all), max over seeds. The same for DNI and "
                "SPG (the stabilisation vanishes on affine fields); VCI makes it zero by construction. Where it "
                "is at round-off the uncorrected schemes pass.\n\n" + markdown_table(dtab.map(_fmt), floatfmt="s"))
    body.append("![patch test heat map](patch.png)\n\nFull table: [patch.csv](patch.csv).")
    write_markdown(STUDY, "Patch tests", body)


if __name__ == "__main__":  # pragma: no cover
    from .common import Progress

    run(progress=Progress())
