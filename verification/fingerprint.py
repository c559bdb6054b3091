"""Fingerprint of the numbers spg produces, to prove a refactor bit-identical.

Every array below is computed through the public API of spg only (names in ``spg.__all__``
and their public attributes and methods), so the same file runs before and after a change
of the package's internal module layout and the two outputs can be compared key by key:

* ``cloud:<cloud>:geometry.<field>``: the particle cloud (positions, nodal-domain volumes,
  centroids, moments, spacings, cells, boundary facets) of six small particle sets, 2D and 3D;
* ``cloud:<cloud>:<scheme>:points.<field>``: every field of the integration seam
  :class:`spg.IntegrationPoints` of ``spg.Discretization(cloud, options).points``, plus
  ``support``, for the schemes "scni", "spg", "dni", "gauss" and a few option variants;
* ``cloud:<cloud>:<scheme>:K.<data|indices|indptr|shape>`` and ``mass``: the stiffness matrix
  (CSR) and lumped mass of :class:`spg.LinearModel`;
* ``cloud:<cloud>:solve.<field>``: a static solve (Dirichlet, traction, body force) with the
  default scheme;
* ``scene:<scene>:<field>``: six explicit scenes built with :meth:`spg.Scene.from_dict` and
  run for exactly :data:`STEPS` steps (``job.run(max_steps=STEPS)``): the coefficients and
  forces of the integrator, its last force record, the body's material state, ``F_acc``, the
  stabilization state, the integration points of the (possibly reset) reference, the
  per-step history, the final fields, step and reset counts, time steps and wall impulses.

Determinism: numba runs on one thread (``NUMBA_NUM_THREADS=1`` before numba is imported,
``numba.set_num_threads(1)`` and ``Job.threads = 1``), so reductions in parallel kernels are
done in one fixed order.

Run (from the repository root)::

    python -m verification.fingerprint --out FILE.npz        # compute, save, print the table
    python -m verification.fingerprint --compare A.npz B.npz  # exit 1 if any key differs

``--compare`` reports each key as equal bit for bit, or its largest absolute difference
relative to the largest |entry| of the array; it fails on a relative difference above
:data:`TOLERANCE`, a missing key, or a changed shape or dtype.
"""
from __future__ import annotations

import os
import sys

if "numba" not in sys.modules:  # before numba starts its thread pool
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse
import hashlib
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: scikit-fem's example mesh (tests/data/meshes/LICENSE-scikit-fem): non-convex, 289 particles, tets
BEAMS_MESH = ROOT / "tests" / "data" / "meshes" / "beams.msh"
#: explicit steps of every scene
STEPS = 200
#: largest relative difference that --compare accepts (relative to the array's largest |entry|)
TOLERANCE = 1e-14

#: integration schemes of every cloud: name -> Options keywords
SCHEMES = {
    "scni": dict(integration="scni"),
    "spg": dict(integration="spg"),
    "dni": dict(integration="dni"),
    "gauss": dict(integration="gauss"),
}
#: the Gauss reference in 3D with one point per direction and sub-cell (order 2 holds 10^6 entries)
GAUSS_3D = dict(integration="gauss", gauss_order=1)
#: further option variants, per cloud (name -> Options keywords)
VARIANTS = {
    "quad2d": {"spg+vci": dict(integration="spg", vci=True),
               "rk-scni": dict(approximation="rk", integration="scni")},
    "tri2d": {"spg-axis-full": dict(integration="spg", stress_points="axis", stabilization="full", beta=0.5)},
    "graded2d": {"dni+vci-centroid": dict(integration="dni", vci=True, nodal_points="centroid")},
    "hex3d": {"spg-sphere": dict(integration="spg", support="sphere", dilation=1.6),
              "rk-spg": dict(approximation="rk", integration="spg", dilation=1.6)},
    "tet3d": {"scni-full": dict(integration="scni", stabilization="full", dilation=(1.5, 1.7, 1.6))},
    "beams3d": {"scni-visible": dict(integration="scni", visibility=True)},
}
E, NU = 1.0, 0.3


# -- particle clouds ---------------------------------------------------------------------------

def graded_axis(n: int, ratio: float = 4.0) -> np.ndarray:
    """Node coordinates on [0, 1] with ``n`` cells growing geometrically (last / first = ratio)."""
    q = ratio ** (1.0 / max(n - 1, 1))
    steps = q ** np.arange(n)
    return np.concatenate([[0.0], np.cumsum(steps) / steps.sum()])


def clouds() -> dict:
    """The six particle sets (name -> ``spg.ParticleCloud``), a few hundred particles each."""
    import meshio

    import spg

    return {
        "quad2d": spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (16, 16), jitter=0.3, seed=1, cell="quad"),
        "tri2d": spg.ParticleCloud.grid((0.0, 0.0), (2.0, 1.0), (20, 10), jitter=0.2, seed=2, cell="tri"),
        "graded2d": spg.ParticleCloud.from_axes([graded_axis(16), graded_axis(12)], cell="quad"),
        "hex3d": spg.ParticleCloud.grid((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (6, 6, 6), jitter=0.3, seed=3,
                                        cell="hex"),
        "tet3d": spg.ParticleCloud.grid((0.0, 0.0, 0.0), (2.0, 1.0, 1.0), (8, 4, 4), jitter=0.2, seed=4,
                                        cell="tet"),
        "beams3d": spg.ParticleCloud.from_mesh(meshio.read(BEAMS_MESH)),
    }


def geometry_arrays(cloud) -> dict:
    """The cloud's arrays: particles, nodal domains, source cells and boundary facets."""
    out = {f"geometry.{k}": getattr(cloud, k) for k in ("X", "volume", "centroid", "second_moment", "spacing",
                                                       "cells", "boundary_particles")}
    F = cloud.facets
    for k in ("nodes", "area", "normal", "centroid", "points", "weights", "point_normals"):
        if getattr(F, k) is not None:
            out[f"geometry.facets.{k}"] = getattr(F, k)
    return out


#: the fields of :class:`spg.IntegrationPoints` (its docstring) and its counts
POINT_FIELDS = ("x", "weight", "role", "parent", "anchor", "cons_ptr", "stab_ptr", "indptr", "indices", "values",
                "trial", "test", "petrov", "stab_values", "n_particles", "n_points", "n_consistency", "n_groups",
                "dim")


def points_arrays(points, prefix: str = "points") -> dict:
    """Every field of an :class:`spg.IntegrationPoints` (flags and counts as 0-d arrays).
    ``test`` is kept only where it differs from ``trial`` (VCI); otherwise the flag
    ``test_equals_trial`` says that it is equal."""
    out = {f"{prefix}.{k}": np.asarray(getattr(points, k)) for k in POINT_FIELDS}
    same = np.array_equal(points.test, points.trial)
    out[f"{prefix}.test_equals_trial"] = np.asarray(same)
    if same:
        del out[f"{prefix}.test"]
    return out


def csr_arrays(K, prefix: str = "K") -> dict:
    """CSR data, indices, indptr and shape of a sparse matrix."""
    K = K.tocsr()
    return {f"{prefix}.data": K.data, f"{prefix}.indices": K.indices, f"{prefix}.indptr": K.indptr,
            f"{prefix}.shape": np.asarray(K.shape, dtype=np.int64)}


def material(dim: int):
    """Linear elastic material (E = 1, nu = 0.3; plane strain in 2D)."""
    import spg

    return spg.LinearElastic(E, NU, plane="strain" if dim == 2 else None)


def scheme_arrays(cloud, options: dict) -> dict:
    """Integration points, supports, stiffness and lumped mass of one scheme on one cloud."""
    import spg

    opts = spg.Options(**options)
    disc = spg.Discretization(cloud, opts)
    out = points_arrays(disc.points)
    out["support"] = disc.support
    model = spg.LinearModel(cloud, material(cloud.dim), options=opts)
    out.update(csr_arrays(model.stiffness()))
    out["mass"] = model.lumped_mass(2.0)
    return out


def solve_arrays(cloud) -> dict:
    """Static solve with the default scheme: clamped at the low end of the longest axis, a
    traction on the high end and a body force (direct solver)."""
    import spg

    X = cloud.X
    lo, hi = X.min(axis=0), X.max(axis=0)
    k = int(np.argmax(hi - lo))
    tol = 1e-9 * float(np.max(hi - lo))
    d = cloud.dim
    traction = np.linspace(0.1, 0.3, d)
    model = spg.LinearModel(cloud, material(d))
    sol = model.solve(dirichlet=[spg.Dirichlet(lambda Y: Y[:, k] <= lo[k] + tol, 0.0)],
                      traction=[spg.Traction(lambda c: c[:, k] >= hi[k] - tol, traction)],
                      body_force=lambda x: np.tile(-0.05 * np.ones(d), (x.shape[0], 1)), solver="direct")
    pts = X[cloud.cells[::max(1, cloud.cells.shape[0] // 7)]].mean(axis=1)  # cell centres, inside the body
    return {"solve.coefficients": sol.coefficients, "solve.displacement": sol.displacement(pts)}


def cloud_fingerprint(progress=None) -> dict:
    """All ``cloud:`` keys."""
    out = {}
    for name, cloud in clouds().items():
        for k, v in geometry_arrays(cloud).items():
            out[f"cloud:{name}:{k}"] = v
        schemes = {**SCHEMES, **({"gauss": GAUSS_3D} if cloud.dim == 3 else {}), **VARIANTS.get(name, {})}
        for scheme, options in schemes.items():
            t0 = time.perf_counter()
            for k, v in scheme_arrays(cloud, options).items():
                out[f"cloud:{name}:{scheme}:{k}"] = v
            if progress:
                progress(f"cloud {name} ({cloud.n} particles, {cloud.dim}D) {scheme}: "
                         f"{time.perf_counter() - t0:.1f} s")
        for k, v in solve_arrays(cloud).items():
            out[f"cloud:{name}:{k}"] = v
    return out


# -- explicit scenes ---------------------------------------------------------------------------

STEEL = {"density": 7850.0, "E": 200e9, "nu": 0.3}
COPPER_JC = {"model": "johnson_cook", "density": 8960.0, "E": 124e9, "nu": 0.34, "A": 90e6, "B": 292e6,
             "n": 0.31, "C": 0.025, "eps_dot0": 1.0, "m": 1.09, "T_room": 293.0, "T_melt": 1356.0,
             "heat_capacity": 383.0, "taylor_quinney": 0.9}
#: every scene records a history row per step, refreshes the stable step every 50 steps and
#: does not stop on the energy balance (a changed number must show as a difference, not a stop)
COMMON = {"output": {"every": 1e-12}, "control": {"dt_every": 50, "energy_limit": 10.0, "energy_warning": 10.0}}


def scenes() -> dict:
    """The six explicit scenes (name -> dict for :meth:`spg.Scene.from_dict`).

    * ``bar2d_wall``: 2D SCNI, elastic, jittered quads onto a frictionless rigid wall, the
      stabilization of reading (a) ("material"), a reference reset every 50 steps;
    * ``taylor3d_j2``: 3D SPG, J2, quarter cylinder onto a rigid wall with two symmetry planes,
      the elastic stabilization modulus, the stretch reset criteria;
    * ``jc2d_friction``: 2D SPG, Johnson-Cook with rate dependence and adiabatic heating,
      jittered triangles hitting a wall with Coulomb friction obliquely, gravity;
    * ``jc3d_scni``: 3D SCNI, Johnson-Cook (rate, heating), tets onto a wall, one symmetry
      plane, the tangent stabilization modulus, a reset every 100 steps;
    * ``dni2d_j2``: 2D DNI, J2, a block compressed by a prescribed velocity between two
      symmetry planes;
    * ``dni3d_elastic``: 3D DNI, elastic, a clamped (``fixed``) hex beam swinging under gravity,
      a reset every 50 steps.
    """
    big = 1.0  # end time far beyond STEPS steps: the runs stop by max_steps
    return {
        "bar2d_wall": {
            "scene": {"name": "bar2d_wall", "dim": 2, "end_time": big, "effects": ["contact"]},
            "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.2, 0.05], "spacing": 0.005,
                         "jitter": 0.2, "seed": 1},
            "discretization": {"integration": "scni", "stabilization_stress": "material",
                               "reset": {"interval": 50}},
            "material": {"model": "elastic", **STEEL},
            "initial": {"velocity": [-50.0, 0.0]},
            "boundary": [{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [1.0, 0.0]}],
        },
        "taylor3d_j2": {
            "scene": {"name": "taylor3d_j2", "dim": 3, "end_time": big,
                      "effects": ["plasticity", "contact", "symmetry"]},
            "geometry": {"shape": "cylinder", "radius": 3.2e-3, "length": 8e-3, "sector": "quarter",
                         "spacing": 0.8e-3},
            "discretization": {"integration": "spg", "stabilization_stress": "elastic",
                               "stabilization_modulus": "elastic",
                               "reset": {"stretch": 1.05, "J_min": 0.9, "J_max": 1.1}},
            "material": {"model": "j2", "density": 8930.0, "E": 117e9, "nu": 0.35, "yield_stress": 400e6,
                         "hardening": 100e6},
            "initial": {"velocity": [0.0, 0.0, -227.0]},
            "boundary": [{"type": "rigid_wall", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                         {"type": "symmetry", "plane": "x"}, {"type": "symmetry", "plane": "y"}],
        },
        "jc2d_friction": {
            "scene": {"name": "jc2d_friction", "dim": 2, "end_time": big,
                      "effects": ["plasticity", "rate_dependence", "thermal_softening", "contact", "friction",
                                  "body_force"]},
            "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.02, 0.01], "spacing": 0.001,
                         "jitter": 0.2, "seed": 2, "cell": "tri"},
            "discretization": {"integration": "spg"},
            "material": COPPER_JC,
            "initial": {"velocity": [60.0, -150.0], "temperature": 300.0},
            "boundary": [{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [0.0, 1.0], "friction": 0.3}],
            "body_force": {"acceleration": [0.0, -9.81e3]},
        },
        "jc3d_scni": {
            "scene": {"name": "jc3d_scni", "dim": 3, "end_time": big,
                      "effects": ["plasticity", "rate_dependence", "thermal_softening", "contact", "symmetry"]},
            "geometry": {"shape": "box", "lower": [0.0, 0.0, 0.0], "upper": [4e-3, 4e-3, 8e-3],
                         "spacing": 1e-3, "jitter": 0.15, "seed": 3, "cell": "tet"},
            "discretization": {"integration": "scni", "reset": {"interval": 100}},
            "material": COPPER_JC,
            "initial": {"velocity": [0.0, 0.0, -200.0]},
            "boundary": [{"type": "rigid_wall", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                         {"type": "symmetry", "plane": "x"}],
        },
        "dni2d_j2": {
            "scene": {"name": "dni2d_j2", "dim": 2, "end_time": big, "effects": ["plasticity", "symmetry"]},
            "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.01, 0.02], "spacing": 0.001,
                         "jitter": 0.2, "seed": 4},
            "discretization": {"integration": "dni"},
            "material": {"model": "j2", **STEEL, "yield_stress": 200e6, "hardening": 2e9},
            "boundary": [{"type": "symmetry", "plane": "x"}, {"type": "symmetry", "plane": "y"},
                         {"type": "velocity", "where": {"axis": "y", "value": 0.02}, "velocity": [0.0, -20.0],
                          "components": ["y"]}],
        },
        "dni3d_elastic": {
            "scene": {"name": "dni3d_elastic", "dim": 3, "end_time": big, "effects": ["body_force"]},
            "geometry": {"shape": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.06, 0.02, 0.02],
                         "spacing": 0.005, "jitter": 0.2, "seed": 5},
            "discretization": {"integration": "dni", "reset": {"interval": 50}},
            "material": {"model": "elastic", **STEEL},
            "initial": {"velocity": [0.0, 5.0, 1.0]},
            "boundary": [{"type": "fixed", "where": {"axis": "x", "value": 0.0}}],
            "body_force": {"acceleration": [0.0, -9.81e4, 0.0]},
        },
    }


def dict_arrays(d: dict | None, prefix: str) -> dict:
    """The array entries of a dict (e.g. a material state), keyed ``<prefix>.<name>``."""
    if d is None:
        return {}
    return {f"{prefix}.{k}": np.asarray(v) for k, v in sorted(d.items()) if isinstance(v, np.ndarray)}


def run_scene(data: dict) -> dict:
    """Build one scene, run :data:`STEPS` steps on one thread and collect its numbers."""
    import spg

    job = spg.Scene.from_dict({**COMMON, **data}).build()
    job.threads = 1
    result = job.run(progress=False, max_steps=STEPS)
    integ, body = job.integ, job.body
    out = {f"integ.{k}": np.asarray(getattr(integ, k)) for k in ("d", "v", "u", "a", "f_int", "f_ext", "time",
                                                                   "step")}
    out.update(dict_arrays(integ.rec, "integ.rec"))
    out.update(dict_arrays(body.state, "state"))
    out["F_acc"] = body.F_acc
    out.update(dict_arrays(body.stab_state, "stab_state"))
    out["mass"] = body.mass
    out["X0"] = body.X0
    out["reference.X"] = body.cloud.X
    out["positions"] = body.positions(integ.d)
    out.update(points_arrays(body.points, "reference.points"))
    for col in result.history.columns:
        out[f"history.{col}"] = result.history[col].to_numpy()
    out.update({f"final.{k}": np.asarray(v) for k, v in sorted(vars(result.final).items())})
    out["steps"] = np.asarray(result.steps)
    out["resets"] = np.asarray(result.resets)
    out["reset_failures"] = np.asarray(result.info["reset_failures"])
    out["dt"] = np.asarray(job.dt)
    out["dt_estimates"] = np.asarray(result.info["dt_estimates"], dtype=float)
    out["stable.vector"] = job.stable.vector
    for i, c in enumerate(job.conditions):
        if isinstance(c, spg.RigidWall):
            out[f"wall{i}.impulse"] = np.asarray(c.impulse)
            out[f"wall{i}.active"] = np.asarray(c.active)
    return out


def scene_fingerprint(progress=None) -> dict:
    """All ``scene:`` keys."""
    out = {}
    for name, data in scenes().items():
        t0 = time.perf_counter()
        arrays = run_scene(data)
        for k, v in arrays.items():
            out[f"scene:{name}:{k}"] = v
        if progress:
            progress(f"scene {name}: {int(arrays['steps'])} steps, {int(arrays['resets'])} reset(s), "
                     f"{int(arrays['reset_failures'])} failed, {time.perf_counter() - t0:.1f} s")
    return out


# -- the fingerprint file ----------------------------------------------------------------------

def single_thread() -> None:
    """Run numba's parallel kernels on one thread (a fixed reduction order)."""
    import numba

    numba.set_num_threads(1)


def fingerprint(progress=None) -> dict:
    """Every key (see the module docstring) -> a numpy array."""
    single_thread()
    out = cloud_fingerprint(progress)
    out.update(scene_fingerprint(progress))
    return {k: np.asarray(v, order="C") for k, v in out.items()}  # (ascontiguousarray makes 0-d 1-d)


def digest(a: np.ndarray) -> str:
    """sha256 of an array's dtype, shape and bytes."""
    h = hashlib.sha256()
    h.update(a.dtype.str.encode())
    h.update(repr(a.shape).encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def table(arrays: dict) -> str:
    """One line per key: sha256 prefix, dtype, shape."""
    w = max(len(k) for k in arrays)
    lines = [f"{'key':<{w}}  {'sha256':<16}  {'dtype':<8}  shape"]
    for k in sorted(arrays):
        a = arrays[k]
        lines.append(f"{k:<{w}}  {digest(a)[:16]}  {a.dtype.str:<8}  {a.shape}")
    lines.append(f"{len(arrays)} keys; total sha256 {total_digest(arrays)[:16]}")
    return "\n".join(lines)


def total_digest(arrays: dict) -> str:
    """sha256 over the sorted keys and their array digests."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(k.encode())
        h.update(digest(arrays[k]).encode())
    return h.hexdigest()


def save(path, arrays: dict) -> None:
    """Write the arrays to an ``.npz`` file (keys as given)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def load(path) -> dict:
    """Read an ``.npz`` fingerprint file."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def difference(a: np.ndarray, b: np.ndarray) -> tuple[str, float]:
    """``("equal", 0)`` if bit for bit equal, ``("shape"|"dtype", inf)`` if not comparable, else
    ``("differs", max |a - b| / max(|a|, |b|))`` (inf where NaNs or infinities do not match)."""
    if a.shape != b.shape:
        return "shape", np.inf
    if a.dtype != b.dtype:
        return "dtype", np.inf
    if a.tobytes() == b.tobytes():
        return "equal", 0.0
    x, y = a.astype(float).ravel(), b.astype(float).ravel()
    finite = np.isfinite(x) & np.isfinite(y)
    if not np.array_equal(np.isfinite(x), np.isfinite(y)) or np.any(x[~finite] != y[~finite]):
        return "differs", np.inf
    diff = float(np.max(np.abs(x - y), initial=0.0))
    scale = float(max(np.max(np.abs(x), initial=0.0), np.max(np.abs(y), initial=0.0)))
    return "differs", (diff / scale if scale > 0 else np.inf) if diff > 0 else 0.0


def compare(path_a, path_b, out=print) -> int:
    """Compare two fingerprint files key by key; returns the number of failing keys."""
    A, B = load(path_a), load(path_b)
    w = max(len(k) for k in set(A) | set(B))
    failed = equal = 0
    for k in sorted(set(A) | set(B)):
        if k not in A or k not in B:
            out(f"{k:<{w}}  MISSING in {path_a if k not in A else path_b}")
            failed += 1
            continue
        kind, rel = difference(A[k], B[k])
        if kind == "equal":
            equal += 1
            out(f"{k:<{w}}  equal")
        elif kind in ("shape", "dtype"):
            failed += 1
            out(f"{k:<{w}}  CHANGED {kind}: {A[k].dtype.str}{A[k].shape} -> {B[k].dtype.str}{B[k].shape}")
        else:
            bad = not rel <= TOLERANCE
            failed += bad
            out(f"{k:<{w}}  {'DIFFERS' if bad else 'differs'}: max |diff| / max |entry| = {rel:.3e}")
    n = len(set(A) | set(B))
    out(f"{n} keys: {equal} equal bit for bit, {n - equal - failed} within {TOLERANCE:g} relative, "
        f"{failed} failing")
    return failed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m verification.fingerprint", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--out", metavar="FILE.npz", help="compute the fingerprint and save it")
    g.add_argument("--compare", nargs=2, metavar=("A.npz", "B.npz"), help="compare two fingerprint files")
    a = p.parse_args(argv)
    if a.compare:
        return 1 if compare(*a.compare) else 0
    t0 = time.perf_counter()

    def progress(msg):
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    arrays = fingerprint(progress)
    save(a.out, arrays)
    print(table(arrays))
    progress(f"wrote {a.out} ({len(arrays)} keys)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
