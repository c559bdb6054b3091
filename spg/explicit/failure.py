"""Bond-based material failure: the effect ``failure`` (scene table ``[failure]``).

A *bond* is a pair of particles (i, j) that the approximation couples: j is a neighbour (its
support covers the point) of an evaluation point whose *owner* is i, in the current reference
configuration. The owner of a point is the particle it belongs to: the parent of an
integration point of the point rule and the particle itself for the particle values (the
discretization passes them, :meth:`spg.integration.discretization.Discretization.neighbors`);
for other points (the boundary-facet points of traction loads) the nearest particle. Breaking bond (i, j) drops
particle j from the neighbour list of every point owned by i and particle i from every point
owned by j (the pair filter :meth:`Failure.approximation`, :mod:`spg.explicit.effects`), so the
kernel weight of the pair is zero and the shape functions are rebuilt from the remaining
neighbours, each still a partition of unity with linear reproduction where enough neighbours
are left (this is the "bond-based failure" of the SPG method: Wu, Wu, Lyu, Magallanes, Koishi
(2018), Comput. Mech. / Wu, Wu, Liu, Wang (2018), FEAD 146; LS-DYNA's SPG card offers the same
criteria). No particle is deleted: the lumped masses stay, and the coefficient velocities are
not touched, so mass and linear momentum ``sum m_J v_J`` are conserved through failure to
round-off.

Criteria (``criterion``: one or more; each with its critical value under its own key, each
alone able to break a bond), evaluated every ``check_every`` steps on the committed state:

* ``"plastic_strain"`` (default): the mean of the two particles' effective plastic strains
  (particle value: the mean over its consistency points) reaches ``plastic_strain``; needs
  ``"plasticity"`` in ``scene.effects``;
* ``"principal_stress"``: the mean of the two particles' largest principal Cauchy stress (of
  the particle-mean stress) reaches ``principal_stress`` (Pa);
* ``"shear_strain"``: the mean of the two particles' largest shear strain, the engineering
  shear of the Hencky strain ``gamma = eps_1 - eps_3`` (principal logarithmic strains of the
  total deformation ``F F_acc``; 3x3 also in plane strain), reaches ``shear_strain``;
* ``"bond_stretch"``: the relative stretch of the pair ``|x_i - x_j| / |X_i - X_j| - 1``
  (current and original particle positions) reaches ``bond_stretch``.

When bonds break the effect asks the job for a reference reset after the step
(:meth:`spg.explicit.job.Job.request_reset`): the current configuration becomes the reference
with zero coefficients (positions and the total deformation ``F_acc`` are continuous) and the
shape functions of the new reference are built without the broken pairs.

**No self-healing.** Broken pairs are kept by particle id and never re-form. A reset (or any
rebuild) meets new pairs (i, j) whose supports overlap only now; such a pair is admitted
unless its segment ``X_i X_j`` crosses the crack surface: the union of the discs, one per
broken bond (a, b), centred at the bond's midpoint, normal to it and of radius
:data:`CRACK_RADIUS` times its length (in the current reference). A refused pair counts as
broken from then on.

**Free mass points.** A particle left with fewer than ``min_bonds`` intact bonds (default: the
dimension, which with the particle itself is the ``dim + 1`` neighbours a linear
approximation needs) loses all its bonds: its points see only itself (value 1, zero
gradient), so it carries no stress and flies on with its velocity. A point that broken bonds
leave with too few or degenerate neighbours takes the constant approximation of its nearest
particle (:attr:`degenerate_points`): no strain, no force, no NaN.

**Resets across a crack** (:meth:`Failure.reference_cells`, the ``reference_cells`` hook of
:mod:`spg.explicit.effects`; docs/method.md section 12). A reset rebuilds the nodal domains on the
source mesh at the moved particles; the cells *across the crack* are left out of it: those with
a pair of vertices that is broken (or refused) and those with a free mass point among their
vertices. Any two vertices of a cell lie within each other's supports, so a cell whose vertices
are all still bonded is deformed by one continuous approximation, and a cell that is not has
lost what keeps it from being stretched over the gap or folded (the moved mesh was refused
there before, and the run went on in the old reference with a jump in its energy). A particle
left without an intact cell shares no material with a neighbour and becomes a free mass point
(then the ``min_bonds`` cascade); that leaves out no further cell. The material of the left-out
cells is carried by their vertices (:mod:`spg.geometry.cut`), so every particle keeps its
integration points and a nodal domain of the material it holds. While no bond is broken and no
particle is free, every cell is kept: the plain reset, bit for bit.

**Where it applies.** A point rule (``integration = "spg"`` or ``"dni"``), with either
approximation. With GMF the points that a broken bond cuts (and any GMF point without a
solution) are evaluated with the linear RK approximation on their remaining neighbours
(:func:`spg.approximation.shape.evaluate`, ``degenerate="nearest"``): next to a crack they lie
on or close to the hull of those neighbours, where the convex approximation has no solution or
unbounded gradients (measured: a 21 x 6 grid cut in two, 36 of 630 points without a GMF
solution; with GMF alone the pulled bar of the tests inverted at step 7). SCNI integrates over
sub-cell faces that two particles share and evaluates once for both, so a broken bond cannot
cut them: refused before any work (:meth:`Failure.check_scene`).

Output fields: ``damage`` (fraction of the particle's first bonds that are broken) and
``free`` (1 for a free mass point).
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial import cKDTree

from .effects import EFFECTS, Effect
from ..approximation.neighbors import Neighbors
from ..core.errors import InputError
from ..core.schema import Key

#: failure criteria and the material effect each needs in ``scene.effects``
CRITERIA = ("plastic_strain", "principal_stress", "shear_strain", "bond_stretch")
NEEDS = {"plastic_strain": "plasticity"}
#: radius of a broken bond's crack disc, relative to the bond's length (current reference):
#: 0.75 makes the discs of neighbouring broken bonds overlap on a regular set (spacing h,
#: bonds up to 2.2 h long), so a segment cannot slip between two of them
CRACK_RADIUS = 0.75
#: smallest eigenvalue ratio of the (unweighted, scaled) moment matrix of a point's remaining
#: neighbours below which the point keeps only its owner (:func:`_ill_conditioned`)
MOMENT_RATIO = 1e-3
#: the approximations and integration schemes the effect works with (see the module docstring)
APPROXIMATIONS = ("rk", "gmf")
SCHEMES = ("spg", "dni")


def _keys(i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """Symmetric pair keys ``min(i, j) * n + max(i, j)`` (int64)."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    return np.minimum(i, j) * n + np.maximum(i, j)


def _member(keys: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """``keys`` in the sorted unique array ``sorted_set`` (bool, same shape as keys)."""
    if sorted_set.size == 0 or keys.size == 0:
        return np.zeros(keys.shape, dtype=bool)
    pos = np.minimum(np.searchsorted(sorted_set, keys), sorted_set.size - 1)
    return sorted_set[pos] == keys


def crosses_crack(Xi: np.ndarray, Xj: np.ndarray, Xa: np.ndarray, Xb: np.ndarray,
                  radius: float = CRACK_RADIUS) -> np.ndarray:
    """For segments ``Xi -> Xj`` (M, d): whether each crosses one of the crack discs of the broken
    bonds ``Xa -> Xb`` (K, d) (centre the bond's midpoint, normal along it, radius ``radius``
    times its length). Candidates come from a k-d tree of the disc centres: O((M + K) log K)."""
    M = Xi.shape[0]
    out = np.zeros(M, dtype=bool)
    if M == 0 or Xa.shape[0] == 0:
        return out
    m = 0.5 * (Xa + Xb)
    ab = Xb - Xa
    L = np.linalg.norm(ab, axis=1)
    ok = L > 0.0
    m, ab, L = m[ok], ab[ok], L[ok]
    if not m.shape[0]:
        return out
    n = ab / L[:, None]
    r = radius * L
    seg = Xj - Xi
    half = 0.5 * np.linalg.norm(seg, axis=1)
    mid = 0.5 * (Xi + Xj)
    lists = cKDTree(m).query_ball_point(mid, half + r.max())
    cnt = np.fromiter((len(x) for x in lists), dtype=np.int64, count=M)
    if not cnt.sum():
        return out
    s = np.repeat(np.arange(M), cnt)
    e = np.fromiter((k for x in lists for k in x), dtype=np.int64, count=int(cnt.sum()))
    di = np.einsum("ij,ij->i", Xi[s] - m[e], n[e])
    dj = np.einsum("ij,ij->i", Xj[s] - m[e], n[e])
    across = di * dj < 0.0
    t = np.where(across, di / np.where(across, di - dj, 1.0), 0.0)
    q = Xi[s] + t[:, None] * seg[s]
    hit = across & (np.linalg.norm(q - m[e], axis=1) <= r[e])
    np.logical_or.at(out, s[hit], True)
    return out


def with_owners(nb: Neighbors, owner: np.ndarray, points: np.ndarray, X: np.ndarray) -> Neighbors:
    """``nb`` with the owner added to every point that no support covers (a row without any
    neighbour), so that such a point takes its owner's constant approximation (value 1, zero
    gradient: it carries no force) instead of failing the evaluation. After bond failure a
    stress point of a particle whose nodal domain a cut reference stretched can lie outside
    every support, its owner's too (measured in the cutting study: 12-37 um from its particle
    at spacings of 12-22 um). ``nb`` itself when every row has a neighbour."""
    counts = np.diff(nb.indptr)
    empty = np.flatnonzero(counts == 0)
    if empty.size == 0:
        return nb
    P = counts.size
    add = np.zeros(P, dtype=np.int64)
    add[empty] = 1
    indptr = np.concatenate([[0], np.cumsum(counts + add)]).astype(np.int64)
    indices = np.empty(indptr[-1], dtype=nb.indices.dtype)
    dx = np.empty((indptr[-1], nb.dx.shape[1]))
    old_pos = np.repeat(indptr[:-1], counts) + (np.arange(nb.indices.size) - np.repeat(nb.indptr[:-1], counts))
    indices[old_pos] = nb.indices
    dx[old_pos] = nb.dx
    pos = indptr[empty]
    indices[pos] = owner[empty]
    dx[pos] = points[empty] - X[owner[empty]]
    cut = np.zeros(P, dtype=bool) if nb.cut is None else nb.cut.copy()
    cut[empty] = True
    return Neighbors(indptr, indices, dx, cut)


def _ill_conditioned(nb: Neighbors, rows: np.ndarray, drop: np.ndarray, owner: np.ndarray,
                     support: np.ndarray) -> np.ndarray:
    """Entries to drop (bool, like ``drop``) so that a point whose remaining neighbours are badly
    spread for a linear approximation keeps only its owner (and then takes the owner's constant
    approximation, :attr:`Failure.degenerate_points`).

    Only the points that lost a pair are examined. Badly spread: the smallest eigenvalue of the
    unweighted moment matrix ``sum_J H_J H_J^T`` (``H = [1, (x - X_J) / a]``, ``a`` the mean
    support of the remaining neighbours) below :data:`MOMENT_RATIO` of its largest: an RK
    approximation on such a set has gradients of size 1 / sqrt(ratio) times the usual, and
    the stable step shrinks by that factor (measured: a bar cut by broken bonds whose nearly
    collinear neighbour sets drove the step down by 1e3 within a few steps and inverted).
    """
    out = np.zeros(drop.shape, dtype=bool)
    hit = np.unique(rows[drop])
    if not hit.size:
        return out
    sel = np.isin(rows, hit) & ~drop
    r = rows[sel]
    d = nb.dx.shape[1]
    loc = np.searchsorted(hit, r)
    cnt = np.bincount(loc, minlength=hit.size).astype(float)
    a = np.zeros((hit.size, d))
    np.add.at(a, loc, support[nb.indices[sel]])
    a = a / np.maximum(cnt, 1.0)[:, None]
    H = np.concatenate([np.ones((r.size, 1)), nb.dx[sel] / np.maximum(a[loc], 1e-300)], axis=1)
    M = np.zeros((hit.size, d + 1, d + 1))
    np.add.at(M, loc, H[:, :, None] * H[:, None, :])
    ev = np.linalg.eigvalsh(M)
    bad = hit[ev[:, 0] < MOMENT_RATIO * ev[:, -1]]
    if bad.size:
        out = np.isin(rows, bad) & (nb.indices != owner[rows])
    return out


def particle_criteria(body, names) -> dict:
    """Particle values of the particle-based criteria ``names`` (out of "plastic_strain",
    "principal_stress", "shear_strain") from the body's committed state: dict name -> (N,)."""
    out = {}
    nc = body.n_cons
    if "plastic_strain" in names:
        out["plastic_strain"] = body.particle_average(np.asarray(body.state["plastic_strain"])[:nc])
    rec = body.last
    if rec is None:
        raise InputError("the failure criteria need a committed force evaluation")
    if "principal_stress" in names:
        sig = body.particle_average(rec["sigma"][:nc])
        sym = 0.5 * (sig + np.swapaxes(sig, 1, 2))
        out["principal_stress"] = np.linalg.eigvalsh(sym)[:, -1]
    if "shear_strain" in names:
        F = rec["F"][:nc]
        Ft = np.einsum("pij,pjk->pik", F, body.F_acc[:nc])
        b = np.einsum("pij,pkj->pik", Ft, Ft)
        lam2 = np.maximum(np.linalg.eigvalsh(b), 1e-300)
        eps = 0.5 * np.log(lam2)
        out["shear_strain"] = body.particle_average(eps[:, -1] - eps[:, 0])
    return out


@EFFECTS.register("failure")
class Failure(Effect):
    """Bond-based failure (see the module docstring): an effect with a ``[failure]`` table.

    Scene keys: ``criterion`` (list out of :data:`CRITERIA`, default ``["plastic_strain"]``),
    one critical value per named criterion (``plastic_strain`` (-), ``principal_stress`` (Pa),
    ``shear_strain`` (-), ``bond_stretch`` (-), each > 0; a value for a criterion not named is
    refused), ``check_every`` (steps, default 1), ``min_bonds`` (default the dimension).

    Attributes (after :meth:`build`)
    ----------
    broken : sorted (B,) int64 keys ``min(i, j) * N + max(i, j)`` of the broken pairs.
    free : (N,) bool, the free mass points.
    counts : dict ``{"broken": ..., "refused": ..., "free": ..., "failure_resets": ...}``.
    """

    kind = "hook"
    TABLE = "failure"
    SCENE_KEYS = (
        Key("criterion", "strings", choices=CRITERIA, default=["plastic_strain"],
            doc="failure criteria, each alone able to break a bond"),
        Key("plastic_strain", "real", lo=0.0, lo_open=True, doc="critical effective plastic strain (-)"),
        Key("principal_stress", "real", lo=0.0, lo_open=True, doc="critical largest principal Cauchy stress (Pa)"),
        Key("shear_strain", "real", lo=0.0, lo_open=True,
            doc="critical largest engineering shear of the Hencky strain, eps_1 - eps_3 (-)"),
        Key("bond_stretch", "real", lo=0.0, lo_open=True,
            doc="critical relative stretch of a bond, |x_i - x_j| / |X_i - X_j| - 1 (-)"),
        Key("check_every", "int", lo=1, default=1, doc="steps between failure checks"),
        Key("min_bonds", "int", lo=1, doc="fewest intact bonds a particle keeps before it becomes a free mass "
                                          "point (default: the dimension)"),
    )
    FIELDS = ("damage", "free")
    #: points left with too few neighbours take their nearest particle's constant approximation
    degenerate_points = "nearest"

    def __init__(self, params: dict | None = None, dim: int | None = None):
        params = dict(params or {})
        params.setdefault("criterion", ["plastic_strain"])
        params.setdefault("check_every", 1)
        super().__init__(params, dim)
        self.criteria = tuple(self.params["criterion"])
        self._check_params(self.params, "failure")
        self.n = None  # particles
        self.broken = np.empty(0, np.int64)  # sorted keys
        self.crack = np.empty(0, np.int64)  # keys of the pairs broken by a criterion (the crack surface)
        self.known = np.empty(0, np.int64)  # every pair admitted so far
        self.free = None
        self.n0 = None  # first bonds per particle
        self.counts = {"broken": 0, "refused": 0, "free": 0, "failure_resets": 0, "failed_resets": 0,
                       "cells_out": 0}
        self._requested = None  # job.resets when a reset was requested
        self._tree = (None, None)
        self._bonds = None  # (i, j) of the intact bonds, cached until the sets change

    # -- scene --------------------------------------------------------------------------------
    @classmethod
    def read_scene(cls, table: dict, where: str, dim: int) -> dict:
        p = super().read_scene(table, where, dim)
        cls._check_params(p, where)
        return p

    @staticmethod
    def _check_params(p: dict, where: str) -> None:
        crit = list(p.get("criterion", ["plastic_strain"]))
        if len(set(crit)) != len(crit):
            raise InputError(f"{where}.criterion = {crit!r} names a criterion twice")
        for c in crit:
            if c not in CRITERIA:
                raise InputError(f"{where}.criterion = {c!r} is not allowed: expected one of {list(CRITERIA)}")
            if p.get(c) is None:
                raise InputError(f"{where}.criterion names {c!r} but {where}.{c} (its critical value) is missing")
        for c in CRITERIA:
            if c not in crit and p.get(c) is not None:
                raise InputError(f"{where}.{c} is given but {where}.criterion = {crit!r} does not name {c!r}: add it "
                                 f"to {where}.criterion or remove {where}.{c}")

    def check_scene(self, scene) -> None:
        """Cross-table checks before any work: the material effects the criteria need and the
        approximation and integration scheme the effect works with."""
        for c in self.criteria:
            need = NEEDS.get(c)
            if need and need not in scene.effects:
                raise InputError(f"failure.criterion names {c!r}, which needs {need!r} in scene.effects (a material "
                                 f"with plastic flow)")
        self.check_options(scene.options, "discretization.")

    @staticmethod
    def check_options(options, prefix: str = "") -> None:
        if options.approximation not in APPROXIMATIONS:
            raise InputError(f"{prefix}approximation = {options.approximation!r}: the failure effect needs "
                             f"{list(APPROXIMATIONS)} (the convex GMF approximation has no solution at points outside "
                             f"the hull of their neighbours, which the points next to a crack are)")
        if options.integration not in SCHEMES:
            raise InputError(f"{prefix}integration = {options.integration!r}: the failure effect needs a point rule "
                             f"{list(SCHEMES)} (SCNI's sub-cell faces are shared by two particles and evaluated once, "
                             f"so a broken bond cannot cut them)")

    # -- the pair filter -----------------------------------------------------------------------
    def _owners(self, cloud, points) -> np.ndarray:
        c, tree = self._tree
        if c is not cloud:
            tree = cKDTree(cloud.X)
            self._tree = (cloud, tree)
        return tree.query(points)[1].astype(np.int64)

    def approximation(self, disc, points, neighbors, owners=None):
        cloud = disc.cloud
        N = cloud.n
        if self.n is None:
            self.n = N
            self.free = np.zeros(N, dtype=bool)
        P = neighbors.indptr.shape[0] - 1
        if P == 0 or neighbors.indices.size == 0:
            return neighbors
        owner = self._owners(cloud, points) if owners is None else np.asarray(owners, dtype=np.int64)
        rows = np.repeat(np.arange(P), np.diff(neighbors.indptr))
        i = owner[rows]
        j = neighbors.indices.astype(np.int64)
        other = i != j
        key = _keys(i, j, N)
        drop = other & (_member(key, self.broken) | self.free[i] | self.free[j])
        new = other & ~drop & ~_member(key, self.known)
        if new.any():
            uk, first = np.unique(key[new], return_index=True)
            if self.crack.size:
                X = cloud.X
                a, b = self.crack // N, self.crack % N
                ii, jj = uk // N, uk % N
                bad = crosses_crack(X[ii], X[jj], X[a], X[b])
                if bad.any():
                    self.broken = np.union1d(self.broken, uk[bad])
                    self.counts["refused"] += int(bad.sum())
                    drop |= other & _member(key, uk[bad])
                uk = uk[~bad]
            self.known = np.union1d(self.known, uk)
            self._bonds = None
        if not drop.any():
            return with_owners(neighbors, owner, points, cloud.X)
        drop |= _ill_conditioned(neighbors, rows, drop, owner, disc.support)
        keep = ~drop
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=P))]).astype(np.int64)
        cut = np.zeros(P, dtype=bool)
        cut[rows[drop]] = True
        if neighbors.cut is not None:
            cut |= neighbors.cut
        return with_owners(Neighbors(indptr, neighbors.indices[keep], neighbors.dx[keep], cut), owner, points, cloud.X)

    # -- the cells of a reset ---------------------------------------------------------------
    def reference_cells(self, body):
        """The source-mesh cells the next reference keeps (the ``reference_cells`` hook,
        :mod:`spg.explicit.effects`): all but the cells *across the crack*, those with a pair of
        vertices that is broken (by a criterion, or refused because it crosses the crack) and
        those with a vertex that is a free mass point (module docstring, "Resets across a
        crack"). A particle left without a kept cell is freed here (with the ``min_bonds``
        cascade, which may free more and so leave out more cells, until none is left without
        one); like a broken bond, that takes effect in the rebuild of this reset. None while no
        bond is broken and no particle is free (the plain reset)."""
        if self.n is None or (not self.broken.size and not self.free.any()):
            return None
        cells = body.cloud.cells
        a, b = np.triu_indices(cells.shape[1], 1)
        cut = _member(_keys(cells[:, a], cells[:, b], self.n), self.broken).any(axis=1)
        for _ in range(100):  # a particle left without an intact cell is freed (with the min_bonds cascade)
            across = cut | self.free[cells].any(axis=1)
            kept = np.zeros(self.n, dtype=bool)
            kept[cells[~across].ravel()] = True
            stranded = ~kept & ~self.free
            if not stranded.any():
                break
            self._free_few(stranded)
        return ~across

    def reset(self, body, remap) -> None:
        """After a successful reset: ``counts["cells_out"]``, the source-mesh cells left out so far."""
        carried = getattr(body, "carried", None)
        self.counts["cells_out"] = 0 if carried is None else int(carried.cells)

    # -- bonds ---------------------------------------------------------------------------------
    def bonds(self) -> tuple[np.ndarray, np.ndarray]:
        """(i, j) of the intact bonds (i < j), neither end a free mass point."""
        if self._bonds is None:
            k = self.known[~_member(self.known, self.broken)]
            i, j = k // self.n, k % self.n
            ok = ~(self.free[i] | self.free[j])
            self._bonds = (i[ok], j[ok])
        return self._bonds

    def _bond_counts(self) -> np.ndarray:
        i, j = self.bonds()
        return np.bincount(i, minlength=self.n) + np.bincount(j, minlength=self.n)

    # -- hooks ---------------------------------------------------------------------------------
    def build(self, job) -> None:
        body = job.body
        self.check_options(body.options)
        if self.n is None:  # a resumed job (its body comes from the checkpoint; load_state follows)
            self.n = body.n_particles
            self.free = np.zeros(self.n, dtype=bool)
        if self.n != body.n_particles:
            raise InputError(f"the failure effect was built for {self.n} particles, the body has {body.n_particles}")
        if "plastic_strain" in self.criteria and "plastic_strain" not in body.state:
            raise InputError("failure.criterion names 'plastic_strain' but the material has no plastic strain "
                             "(name 'plasticity' in scene.effects)")
        if self.n0 is None:
            self.n0 = np.maximum(self._bond_counts(), 1)
        self.min_bonds = int(self.params.get("min_bonds") or body.dim)

    def step(self, job) -> None:
        if self._requested is not None:
            if job.resets == self._requested:  # the requested reset failed: rebuild in the old reference
                self.counts["failed_resets"] += 1
                if self.counts["failed_resets"] == 1:
                    warnings.warn(f"{job.name}: the reset after bond failure failed; the shape functions are rebuilt "
                                  f"in the old reference (positions jump by the change of the approximation)",
                                  RuntimeWarning, stacklevel=2)
                job.body.rebuild_approximation()
            self._requested = None
        if job.integ.step % int(self.params["check_every"]):
            return
        n_new = self.check(job.body, job.integ.d)
        if n_new:
            self.counts["failure_resets"] += 1
            self._requested = job.resets
            job.request_reset(f"failure: {n_new} bond(s) broke")

    def check(self, body, d) -> int:
        """Break the bonds whose criteria pass (and free the particles left with too few);
        returns the number of newly broken bonds (those that take effect at the next rebuild)."""
        i, j = self.bonds()
        if not i.size:
            return 0
        hit = np.zeros(i.size, dtype=bool)
        pc = particle_criteria(body, [c for c in self.criteria if c != "bond_stretch"])
        for c, q in pc.items():
            hit |= 0.5 * (q[i] + q[j]) >= self.params[c]
        if "bond_stretch" in self.criteria:
            x = body.positions(d)
            L0 = np.linalg.norm(body.X0[i] - body.X0[j], axis=1)
            L = np.linalg.norm(x[i] - x[j], axis=1)
            hit |= L >= (1.0 + self.params["bond_stretch"]) * L0
        if not hit.any():
            return 0
        k = _keys(i[hit], j[hit], self.n)
        self.broken = np.union1d(self.broken, k)
        self.crack = np.union1d(self.crack, k)
        self.counts["broken"] += int(k.size)
        self._bonds = None
        self._free_few()
        return int(k.size)

    def _free_few(self, also=None) -> None:
        """Free the particles ``also`` ((N,) bool, optional) and then those left with fewer than
        ``min_bonds`` intact bonds, until none is."""
        if also is not None and (also & ~self.free).any():
            self.free |= also
            self._bonds = None
        min_bonds = getattr(self, "min_bonds", None) or int(self.params.get("min_bonds") or self.dim)
        for _ in range(100):
            few = (self._bond_counts() < min_bonds) & ~self.free
            if not few.any():
                break
            self.free |= few
            self._bonds = None
        self.counts["free"] = int(self.free.sum())

    def fields(self, job) -> dict:
        if self.n0 is None:
            return {}
        return {"damage": 1.0 - self._bond_counts() / self.n0, "free": self.free.astype(float)}

    def state(self) -> dict:
        return dict(n=self.n, broken=self.broken, crack=self.crack, known=self.known, free=self.free, n0=self.n0,
                    counts=dict(self.counts), requested=self._requested)

    def load_state(self, state: dict) -> None:
        self.n = state["n"]
        self.broken, self.crack, self.known = state["broken"], state["crack"], state["known"]
        self.free, self.n0 = state["free"], state["n0"]
        self.counts = dict(state["counts"])
        self._requested = state["requested"]
        self._bonds = None


__all__ = ["CRACK_RADIUS", "CRITERIA", "Failure", "crosses_crack", "particle_criteria", "with_owners"]
