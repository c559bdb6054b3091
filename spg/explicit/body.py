"""A deformable body of the explicit engine: discretization + material + density + state.

Total-Lagrangian SPG between reference resets (Wu, Wu, Liu, Wang 2018, FEAD 146): the shape
functions and their reference gradients come once per reference configuration from the
integration seam :class:`spg.integration.discretization.IntegrationPoints`, and every step only

    F_p = I + sum_J d_J (x) grad Psi_J(x_p)                     (all points p)
    tau_p = material.update(F_p F_acc,p)                          (Kirchhoff stress)
    P_p = tau_p / J_acc,p F_p^-T                                  (first Piola, current reference)
    f_J = sum_c w_c P_c grad Psi_J(x_c)
          + beta sum_s w_s Pst_s (grad Psi_J(x_s) - grad Psi_J(x_a(s)))

``F_acc`` is the deformation of the current reference from the original configuration
(identity until the first reset), so the material always sees the total deformation and
its history is carried through resets unchanged.

Stabilization (``stabilization_stress`` and ``stabilization_modulus``; default reading (b) with
the tangent modulus): one class per reading in :mod:`spg.explicit.stabilization`, which owns its
state, its stress at the stabilization points and its remap through a reset.

``Options.stabilization`` = "deviatoric" (default) keeps the deviatoric part only (no
volumetric locking), "full" the whole tensor. Plane strain (``dim = 2``): F is 3x3 with
``F_33 = 1``; the in-plane block of P makes the force.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .effects import hook
from .kernels import explicit as nbx
from .kernels import rows as nrx
from .rows import anchored_rows
from .stabilization import STAB_READINGS, make_stabilization, resolve_stabilization  # noqa: F401
from ..integration.mass import lumped_mass
from ..integration.discretization import Discretization
from ..core.errors import InputError, InputTypeError
from ..core.options import Options
from ..geometry.cut import cut_reference
from ..geometry.particles import ParticleCloud
from ..integration.points import IntegrationPoints

#: Relative step of the inward nudge of hull particles before evaluating u^h there (GMF
#: functions have no Newton solution exactly on the convex hull; 1e-7 of the distance to the
#: nodal-domain centroid moves the value by far less than round-off of the displacement).
HULL_NUDGE = 1e-7
#: storage of the gradient rows the explicit force streams: "float64" (the default: the seam's
#: rows as they are, with int32 column copies for the gather) or "float32" (anchored rows,
#: :mod:`spg.explicit.rows`: 16 instead of 28 bytes an entry in 3D, affine fields, rigid
#: motions and momentum to round-off). Measured on the Taylor bar, one thread (2-core AMD EPYC,
#: 32 MB L3, shared with other work): kinematics 2.9 / 9.7 / 33.9 ms (float32) against
#: 2.3 / 8.5 / 26.9 ms (float64) at 0.53 / 0.4 / 0.27 mm, gather 2.6 / 8.8 / 31.7 against
#: 2.4 / 7.7 / 31.4 ms: the kernels are bound by arithmetic here, not by memory, so the smaller
#: rows do not pay and the default keeps float64
ROW_PRECISIONS = ("float32", "float64")


@dataclass(frozen=True, eq=False)
class PointRemap:
    """What a reference reset did to the integration points (the ``remap`` of the effects'
    ``reset`` hook, :mod:`spg.explicit.effects`).

    ``perm`` (P,) int64: new point -> old point (from :func:`match_points` where the
    stabilization points carry history, the identity otherwise); ``old_points`` / ``new_points``
    the :class:`spg.IntegrationPoints` before and after; ``old_cloud`` / ``new_cloud`` the
    particles before (the previous reference) and after (the moved particles, same order).
    """

    perm: np.ndarray
    old_points: IntegrationPoints
    new_points: IntegrationPoints
    old_cloud: ParticleCloud
    new_cloud: ParticleCloud


class Body:
    """One body: reference discretization, material, lumped mass and material state.

    Parameters
    ----------
    cloud : ParticleCloud (reference configuration; SI units).
    material : a finite-strain material of :mod:`spg.materials`.
    density : mass density (> 0).
    options : :class:`spg.Options` (integration scheme, beta, stabilization, ...).
    effects : effects the material must supply (subset of :data:`spg.EFFECTS`).
    stabilization_stress : "elastic" (b, default) or "material" (a), see the module docstring.
    stabilization_modulus : "tangent" (default with "elastic") or "elastic"; reading (b) only.
    temperature : initial temperature (with ``"thermal_softening"``).
    hooks : effect objects (:mod:`spg.explicit.effects`) whose ``approximation`` hooks filter the
        neighbour pairs of every shape-function evaluation (the discretization's
        ``pair_filters``) and whose ``reset`` hooks run at the end of :meth:`reset`. A
        :class:`spg.explicit.job.Job` adds its effects here (:meth:`add_hooks`).
    row_precision : "float64" (default) or "float32": storage of the gradient rows the force
        streams (:data:`ROW_PRECISIONS`, :mod:`spg.explicit.rows`).

    Attributes
    ----------
    mass : (N,) lumped mass ``rho V_I`` (fixed for the whole run, also across resets).
    state : material history of the material points (consistency points, plus the
        stabilization points with ``"material"``).
    particle_values : (N, N) CSR matrix of ``Psi_J(X_I)`` (row I, column J): the particle
        positions ``x_I = X_I + particle_values @ d`` (see :meth:`positions`).
    hooks : tuple of the hook objects.
    last_point_map : (P,) point map new -> old of the last reference reset (None before one).
    carried : :class:`spg.geometry.cut.Carried` sub-cells of the source-mesh cells left out
        across a crack, carried by their particles (absent until a reset leaves a cell out).
    timings : accumulated wall times ("kinematics", "material", "force").
    """

    def __init__(self, cloud: ParticleCloud, material, density: float, options: Options | None = None,
                 effects=frozenset(), stabilization_stress: str = "elastic", temperature=None,
                 stabilization_modulus: str | None = None, hooks=(), row_precision: str = "float64"):
        if not isinstance(cloud, ParticleCloud):
            raise InputTypeError(f"cloud must be a spg.ParticleCloud, got {type(cloud).__name__}")
        stabilization_modulus = resolve_stabilization(stabilization_stress, stabilization_modulus)
        if row_precision not in ROW_PRECISIONS:
            raise InputError(f"row_precision must be one of {ROW_PRECISIONS}, got {row_precision!r}")
        self.row_precision = row_precision
        self.stabilization_modulus = stabilization_modulus
        self.options = Options() if options is None else options
        self.material = material
        self.effects = frozenset(effects)
        self.stabilization_stress = stabilization_stress
        self.dim = cloud.dim
        self.X0 = cloud.X.copy()
        self.density = float(density)
        self.timings = {"kinematics": 0.0, "material": 0.0, "force": 0.0, "setup": 0.0}
        lam, mu = material.elastic_moduli()
        self.lam, self.mu = lam, mu
        self._elastic_twin = material.elastic(self.dim)
        self.hooks = tuple(hooks)
        self.last_point_map = None
        #: (N, dim, dim) support frames of the adaptive kernel (``Options.kernel = "adaptive"``,
        #: :mod:`spg.approximation.frames`), mapped with the deformation at every reset; else None
        self.frames = None
        if self.options.kernel == "adaptive":
            from ..approximation.frames import initial_frames
            from ..approximation.neighbors import dilation_vector, support_sizes

            self.frames = initial_frames(support_sizes(cloud.spacing, dilation_vector(self.options.dilation,
                                                                                      cloud.dim)))
        self.set_reference(cloud)
        self.stabilization = make_stabilization(stabilization_stress, stabilization_modulus, lam, mu, self.dim,
                                                self.options.stabilization, self.points.n_points - self.n_cons)
        self.mass = lumped_mass(self.points, self.density)
        n = self.n_material_points
        self.state = material.initial_state(n, self.effects, temperature=temperature)
        self.F_acc = np.tile(np.eye(3), (n, 1, 1))
        self._pending = None
        self.last = None  # the committed evaluation (F, P, Pst, tau, J)

    def __getstate__(self) -> dict:
        """Pickle (checkpoint) without the hooks (the effects of a run are checkpointed by their ``state()``; a
        resumed job attaches its own with :meth:`set_hooks`)."""
        import copy

        state = dict(self.__dict__)
        state["hooks"] = ()
        disc = state.get("disc")
        if disc is not None and getattr(disc, "pair_filters", ()):
            disc = copy.copy(disc)
            disc.pair_filters = ()
            state["disc"] = disc
        return state

    def __setstate__(self, state: dict) -> None:
        """Unpickle (a checkpoint of this layout: :data:`spg.explicit.job.CHECKPOINT_VERSION`;
        earlier layouts are refused by the job before they reach here): the scratch that
        :meth:`__getstate__` left out is rebuilt."""
        self.__dict__.update(state)
        self.F_acc = self._F_acc  # det F_acc and the identity flag

    # -- hooks --------------------------------------------------------------------------------
    def _pair_filters(self) -> tuple:
        return tuple(f for f in (hook(h, "approximation") for h in self.hooks) if f is not None)

    def set_hooks(self, hooks) -> None:
        """Replace the hook objects (a resumed job attaches its effects; the shape functions are
        not rebuilt: see :meth:`rebuild_approximation`)."""
        self.hooks = tuple(hooks)
        self.disc.pair_filters = self._pair_filters()

    def add_hooks(self, hooks) -> None:
        """Add hook objects not yet attached (by identity); if one of them changes the
        approximation, the shape functions are rebuilt (:meth:`rebuild_approximation`)."""
        new = []
        for h in hooks:
            if all(h is not g for g in self.hooks + tuple(new)):
                new.append(h)
        if not new:
            return
        self.set_hooks(self.hooks + tuple(new))
        if any(hook(h, "approximation") is not None for h in new):
            self.rebuild_approximation()

    # -- reference configuration --------------------------------------------------------------
    def set_reference(self, cloud: ParticleCloud) -> None:
        """Make ``cloud`` the reference configuration: discretization (with the hooks' pair
        filters), integration points, force gather, particle values and the per-reference
        scratch. The material history, ``F_acc`` and the mass are not touched (the callers,
        :meth:`__init__`, :meth:`reset` and :meth:`rebuild_approximation`, own them)."""
        t0 = time.perf_counter()
        self.cloud = cloud
        self.disc = Discretization(cloud, self.options, self._pair_filters(), getattr(self, "frames", None))
        p = self.disc.points
        self.points = p
        self.n_cons = p.n_consistency
        self.build_gather(consistency_rows_are_means(p))
        # values at the particles, for the current positions x_I = X_I + u^h(X_I)
        self.particle_values = self._particle_values(cloud)
        # consistency points of each particle, for particle fields (stress, J, plastic strain)
        par = p.parent[: self.n_cons]
        own = par >= 0
        self._cons_owner = par
        cnt = np.bincount(par[own], minlength=p.n_particles).astype(float)
        self._cons_count = np.maximum(cnt, 1.0)
        # per-point loads (consistency, stabilization) of the force gather: scratch of this reference
        self._loads = (np.empty((p.n_points, self.dim, self.dim)), np.empty((p.n_points, self.dim, self.dim)))
        S = 0 if self._rows is None else self._rows.anc.shape[0]
        self._anchored_loads = np.empty((S, self.dim, self.dim))
        self.timings["setup"] = self.timings.get("setup", 0.0) + time.perf_counter() - t0

    def rebuild_approximation(self) -> None:
        """Rebuild the shape functions and the integration points of the current reference
        (same particles, same cloud) with the hooks' current pair filters, for an effect that
        changed its pair set. The points do not change (their number and grouping are checked),
        so the material history, ``F_acc``, the tangent stabilization state and the mass are
        kept; the last committed evaluation (``last``) stays that of the old functions until the
        next force evaluation. If the rebuild fails the body is unchanged and the error
        (``InputError`` / ``ValueError``) is raised."""
        old = self.points
        saved = dict(self.__dict__)
        try:
            self.set_reference(self.cloud)
            new = self.points
            if (new.n_points != old.n_points or not np.array_equal(new.stab_ptr, old.stab_ptr)
                    or not np.array_equal(new.cons_ptr, old.cons_ptr)):
                raise InputError(f"rebuilding the approximation changed the integration points "
                                 f"({old.n_points} -> {new.n_points} or their grouping)")
        except (InputError, ValueError):
            self.__dict__.clear()
            self.__dict__.update(saved)
            raise

    @property
    def gather_from_subcells(self) -> bool:
        """Whether F at the consistency points comes from the stabilization points (sub-cells)
        and their loads are folded onto them (see :meth:`build_gather`)."""
        return self._means

    @property
    def streamed_entries(self) -> int:
        """Number of gradient entries the force gather streams per evaluation (anchored rows:
        the stored entries and one anchor entry per streamed point)."""
        if self._rows is not None:
            return self._rows.n_entries + int(self._rows.anc.shape[0])
        return int(self._col_row.shape[0])

    @property
    def streamed_bytes(self) -> int:
        """Bytes of the gradient rows one force evaluation streams: the kinematics rows and the
        gather's column copies (index and gradient entries), or the anchored rows with their
        per-point anchor entries and corrections."""
        r = self._rows
        if r is not None:
            return int(2 * (r.r_col.nbytes + r.r_g.nbytes) + r.ga.nbytes + r.Ainv.nbytes + r.anc.nbytes)
        p = self.points
        start = int(p.indptr[self.n_cons]) if self._means else 0
        m = p.indices.shape[0] - start
        rows = m * (p.indices.itemsize + p.trial.shape[1] * p.trial.itemsize)
        cols = self._col_row.nbytes + self._col_trial.nbytes + (self._col_test.nbytes if p.petrov else 0)
        return int(rows + cols)

    @property
    def anchored(self) -> bool:
        """Whether the force streams anchored float32 rows (:mod:`spg.explicit.rows`)."""
        return self._rows is not None

    @property
    def pending_state(self):
        """Material state of the pending (not yet committed) force evaluation, or None."""
        return None if self._pending is None else self._pending[0]

    def build_gather(self, means: bool) -> None:
        """Column-ordered copies of the gradient rows for the force gather. ``means``: the
        consistency rows are the weighted means of their groups' stabilization rows
        (:func:`consistency_rows_are_means`), so F at the consistency points comes from the
        stabilization points and their loads are folded onto them: only the stabilization
        rows are streamed (the consistency rows of a smoothing scheme, the union of their
        sub-cells' neighbours, hold about a fifth of the entries in 3D).

        Called by :meth:`set_reference` with the detected value; public as a test and
        benchmark hook (``build_gather(False)`` forces the full gather, the same force to
        round-off)."""
        p = self.points
        self._means = bool(means)
        start = int(p.indptr[self.n_cons]) if self._means else 0
        self._rows = None
        if self.row_precision == "float32":
            self._rows = anchored_rows(p, self.cloud.X, self.n_cons if self._means else 0,
                                       periodic=self.cloud.period is not None)
        if self._rows is not None:
            self._col_ptr = self._col_row = self._col_trial = self._col_test = None
            return
        idx = p.indices[start:]
        order = np.argsort(idx, kind="stable")
        self._col_ptr = np.zeros(p.n_particles + 1, dtype=np.int64)
        np.cumsum(np.bincount(idx, minlength=p.n_particles), out=self._col_ptr[1:])
        row_of = p.rows()[start:]
        # point of every entry in column order (int32 where it fits: half the memory)
        row_type = np.int32 if p.n_points < 2**31 else np.int64
        self._col_row = np.ascontiguousarray(row_of[order], dtype=row_type)
        self._col_trial = np.ascontiguousarray(p.trial[start:][order])
        self._col_test = np.ascontiguousarray(p.test[start:][order]) if p.petrov else self._col_trial

    def _particle_values(self, cloud):
        """(N, N) CSR matrix of Psi_J(X_I) (the positions x_I = X_I + u^h(X_I)).

        Boundary particles are evaluated on their facet plane (the facet-plane approximation
        that the weak Kronecker property says the full one tends to there: exact, so an affine
        motion keeps the boundary particles on their facet planes through a reset). Where that
        has no solution (edges and corners of the hull, concave spots) they are nudged towards
        their nodal-domain centroid by HULL_NUDGE (an error of |grad u| HULL_NUDGE h in the
        position); where the convex approximation still has no solution (a concave spot of a
        deformed boundary after a reset) larger nudges are tried and finally the particle takes
        its own coefficient (Psi_J(X_I) = delta_IJ, the weak Kronecker value at a hull vertex)."""
        import scipy.sparse as sp

        from ..geometry.facets import boundary_normals

        b = np.asarray(cloud.boundary_particles, dtype=np.int64)
        on_plane = None
        nrm = boundary_normals(cloud, cloud.X[b]) if b.size else None
        if nrm is not None and self.options.approximation == "gmf":
            sfb = self.disc.evaluate(cloud.X[b], gradients=False, normals=nrm, tolerate=np.ones(b.size, bool),
                                     owners=b)
            good = (sfb.status == 0) & np.any(nrm != 0.0, axis=1)
            if good.any():
                on_plane = (b[good], sfb.matrix().tocsr()[np.flatnonzero(good)])
        X = cloud.X.copy()
        X[b] += HULL_NUDGE * (cloud.centroid[b] - cloud.X[b])
        boundary = np.zeros(cloud.n, dtype=bool)
        boundary[b] = True
        # inner particles must evaluate; boundary ones that fail are tried again, all at once,
        # with larger nudges towards their nodal-domain centroid, and finally take their own
        # coefficient (one batched evaluation per nudge, not a Python loop over particles)
        sf = self.disc.evaluate(X, gradients=False, tolerate=boundary, owners=np.arange(cloud.n))
        M = sf.matrix().tocsr()
        failed = np.flatnonzero(sf.status != 0) if sf.status is not None else np.empty(0, np.int64)
        for nudge in (1e-4, 1e-2, 1e-1):
            if not failed.size:
                break
            xi = cloud.X[failed] + nudge * (cloud.centroid[failed] - cloud.X[failed])
            sfn = self.disc.evaluate(xi, gradients=False, tolerate=np.ones(failed.size, bool), owners=failed)
            ok = sfn.status == 0
            if ok.any():
                M = _replace_rows(M, failed[ok], sfn.matrix().tocsr()[np.flatnonzero(ok)])
            failed = failed[~ok]
        if failed.size:
            eye = sp.csr_matrix((np.ones(failed.size), (np.arange(failed.size), failed)),
                                shape=(failed.size, cloud.n))
            M = _replace_rows(M, failed, eye)
        return M if on_plane is None else _replace_rows(M, *on_plane)

    @property
    def n_particles(self) -> int:
        return self.points.n_particles

    @property
    def stab_state(self) -> dict | None:
        """The stabilization's own history (``Sigma``, ``E`` (S, 3, 3) of the tangent reading;
        None for the others)."""
        return self.stabilization.state

    @property
    def n_material_points(self) -> int:
        return self.points.n_points if self.stabilization.material_at_stabilization_points else self.n_cons

    def positions(self, d: np.ndarray) -> np.ndarray:
        """Current particle positions ``x_I = X_I + u^h(X_I)`` (N, dim)."""
        return self.cloud.X + self.particle_values @ d

    def displacement(self, d: np.ndarray) -> np.ndarray:
        """Particle displacements from the original configuration (N, dim)."""
        return self.positions(d) - self.X0

    # -- forces --------------------------------------------------------------------------------
    def _kinematics(self, d):
        """F (P, 3, 3) at all points and J = det F (P,)."""
        p = self.points
        F = np.empty((p.n_points, 3, 3))
        J = np.empty(p.n_points)
        d = np.ascontiguousarray(d, dtype=float)
        r = self._rows
        if r is not None:
            nrx.anchored_deformation_gradients(r.r_ptr, r.r_col, r.r_g, r.anc, r.Ainv, d, r.start, F, J)
            if self._means:
                nbx.consistency_from_means(F, J, p.weight, p.cons_ptr, p.stab_ptr, self.n_cons)
        elif self._means:
            nc = self.n_cons
            nbx.deformation_gradients(p.indptr[nc:], p.indices, p.trial, d, F[nc:], J[nc:])
            nbx.consistency_from_means(F, J, p.weight, p.cons_ptr, p.stab_ptr, nc)
        else:
            nbx.deformation_gradients(p.indptr, p.indices, p.trial, d, F, J)
        return F, J

    @property
    def F_acc(self) -> np.ndarray:
        """(n_material_points, 3, 3) deformation of the current reference from the original one."""
        return self._F_acc

    @F_acc.setter
    def F_acc(self, value) -> None:
        self._F_acc = np.ascontiguousarray(value, dtype=float)
        self._J_acc = np.linalg.det(self._F_acc)  # once per reference, not per force evaluation
        # until the first reset F_acc = I: F F_acc = F exactly, so the product is skipped
        self._F_acc_identity = bool(np.all(self._F_acc == np.eye(3)))

    def _stress(self, F, material, state, dt, effects):
        """Material update at the material points: (P (P_pts,3,3), sigma, J, tau, state, dw, bad)."""
        F_acc, J_acc = self._F_acc, self._J_acc
        nm = F_acc.shape[0]
        Fm = F[:nm]
        if self._F_acc_identity:
            Ft = Fm
        else:
            Ft = np.empty_like(Fm)
            nbx.compose(Fm, F_acc, Ft)
        tau, new_state, dw = material.update(Ft, state, dt, effects)
        P = np.empty_like(Fm)
        sig = np.empty_like(Fm)
        Jinc = np.empty(nm)
        bad = np.empty(nm, dtype=np.int64)
        nbx.first_piola(Fm, tau, J_acc, P, sig, Jinc, bad)
        return P, sig, Jinc * J_acc, new_state, dw / J_acc, bad

    def internal_force(self, d: np.ndarray, dt: float = 0.0):
        """Internal force (N, dim) at coefficients ``d`` and the evaluation record.

        The new material state is kept pending until :meth:`commit`; a second call before
        it starts again from the committed state. Returns ``(f, rec)`` where ``rec`` has
        ``F`` (P,3,3), ``P`` (material points), ``Pst`` (stabilization points), ``sigma``
        (Cauchy), ``J``, ``dw`` (plastic work per reference volume, material points) and
        ``bad`` (points with J <= 0 or non-finite).
        """
        p = self.points
        t0 = time.perf_counter()
        F, Jp = self._kinematics(d)
        t1 = time.perf_counter()
        bad = np.flatnonzero(~(Jp > 0.0) | ~np.isfinite(Jp))
        if bad.size:
            q = int(bad[0])
            raise InputError(f"J = {Jp[q]:.4g} <= 0 (or not finite) at integration point {q} of particle "
                             f"{int(p.parent[q])} ({bad.size} point(s))")
        try:
            P, sig, J, new_state, dw, bad = self._stress(F, self.material, self.state, dt, self.effects)
        except InputError as exc:
            raise _nonadmissible(exc) from None
        t2 = time.perf_counter()
        stab = self.stabilization.prepare(self.material, self.state, sig, new_state, self.n_cons)
        f, Pst = self._assemble(F, P, stab)
        t3 = time.perf_counter()
        self.timings["kinematics"] += t1 - t0
        self.timings["material"] += t2 - t1
        self.timings["force"] += t3 - t2
        rec = dict(F=F, P=P, Pst=Pst, sigma=sig, J=J, dw=dw, bad=bad)
        self._pending = (new_state, rec, stab)
        return f, rec

    def _assemble(self, F, P, stab=None):
        """Force gather of the point stresses; ``stab``: the stabilization's data of this
        evaluation (:meth:`spg.explicit.stabilization.Stabilization.prepare`; None: the elastic
        stabilization stress, as for the stable-step estimate)."""
        p = self.points
        nc, dim = self.n_cons, self.dim
        S = p.n_points - nc
        Pst = np.empty((S, 3, 3))  # every kernel below writes all of it
        if S:
            Ra = np.empty((nc, 3, 3))
            if self.stabilization.needs_rotations():
                nbx.polar_rotations(F[:nc], dim, Ra)
            self.stabilization.stress(F, P, Ra, p.anchor, nc, stab, Pst)
        Tc, Ts = self._loads
        nbx.point_loads(P, Pst, p.weight, nc, p.cons_ptr, p.stab_ptr, p.anchor, float(self.options.beta), dim,
                        not p.petrov, Tc, Ts)
        f = np.zeros((p.n_particles, dim))
        if self._means:
            nbx.fold_consistency_loads(Tc, p.weight, p.cons_ptr, p.stab_ptr, nc, dim)
        r = self._rows
        if r is not None:
            Tp = self._anchored_loads
            nrx.anchored_loads(Tc, r.Ainv, r.start, Tp)
            nrx.anchored_gather(r.c_ptr, r.c_row, r.c_g, r.a_ptr, r.a_pts, r.ga, Tp, f)
        elif p.petrov:
            nbx.gather_forces(self._col_ptr, self._col_row, self._col_test, Tc, f)
            nbx.gather_forces(self._col_ptr, self._col_row, self._col_trial, Ts, f)
        else:
            nbx.gather_forces(self._col_ptr, self._col_row, self._col_trial, Tc, f)
        return f, Pst

    def commit(self) -> None:
        """Accept the pending evaluation (its material state becomes the state)."""
        if self._pending is None:
            return
        self.state, self.last, stab = self._pending
        self.stabilization.commit(stab)
        self._pending = None

    def elastic_force(self, d: np.ndarray) -> np.ndarray:
        """Internal force of the elastic twin (``material.elastic(dim)``: same elastic constants,
        no history) at ``d``: the stiffness seen by the stable-step estimate."""
        F, _ = self._kinematics(d)
        P, *_ = self._stress(F, self._elastic_twin, {}, 0.0, frozenset())
        f, _ = self._assemble(F, P)
        return f

    def energies(self, rec_old, rec_new):
        """Work increments of one step by the trapezoidal rule on the point stresses:
        ``(consistency work, stabilization work, plastic work)``."""
        p = self.points
        nc, dim = self.n_cons, self.dim
        n = p.n_points
        partial = np.empty(((n + nbx.CHUNK - 1) // nbx.CHUNK, 2))
        Pst_new, Pst_old = rec_new["Pst"], rec_old["Pst"]
        if Pst_new.shape[0] == 0:  # no stabilization points: an empty (1, 3, 3) stand-in is never read
            Pst_new = Pst_old = np.zeros((1, 3, 3))
        nbx.step_work(rec_old["F"], rec_new["F"], rec_old["P"], rec_new["P"], Pst_old, Pst_new, p.weight,
                      p.anchor, nc, dim, partial)
        cons = float(partial[:, 0].sum())
        stab = float(self.options.beta * partial[:, 1].sum()) if n > nc else 0.0
        plastic = float(p.weight[:nc] @ rec_new["dw"][:nc])
        return cons, stab, plastic

    # -- particle fields -----------------------------------------------------------------------
    def particle_average(self, values: np.ndarray) -> np.ndarray:
        """Mean of per-consistency-point values over each particle's consistency points."""
        own = self._cons_owner >= 0
        v = values[: self.n_cons][own]
        out = np.zeros((self.n_particles,) + v.shape[1:])
        np.add.at(out, self._cons_owner[own], v)
        return out / self._cons_count.reshape((-1,) + (1,) * (v.ndim - 1))

    # -- reference reset -----------------------------------------------------------------------
    def _reference_cells(self):
        """(E,) bool over ``cloud.cells``: the cells every hook's ``reference_cells`` keeps, or
        None when they keep all of them."""
        keep = None
        for h in self.hooks:
            fn = hook(h, "reference_cells")
            k = None if fn is None else fn(self)
            if k is None:
                continue
            k = np.asarray(k, dtype=bool)
            if k.shape != (self.cloud.cells.shape[0],):
                raise InputError(f"{type(h).__name__}.reference_cells returned shape {k.shape}, expected "
                                 f"({self.cloud.cells.shape[0]},): one entry per source-mesh cell")
            keep = k.copy() if keep is None else keep & k
        return None if keep is None or keep.all() else keep

    def reset(self, d: np.ndarray) -> None:
        """Make the current configuration the reference (updated Lagrangian kernel).

        The particles move to ``x_I = X_I + u^h(X_I)``; the source mesh keeps its
        connectivity, so the nodal domains and their sub-cells are rebuilt on the moved
        vertices (they move with the material) together with volumes, centroids, moments,
        supports, neighbours and shape functions. The material history is carried over
        point by point and ``F_acc <- F F_acc``; the lumped mass is kept (mass and the
        momentum ``sum m v`` are unchanged to round-off). The caller sets d to zero.

        "Point by point" needs the new points of a group to be the old ones moved with the
        material. Sub-cells keep their mesh order, but a point rule lays its stress points out
        afresh along the principal axes of the new moments (eigenvalue order and eigenvector
        signs change under rotation and stretch), so each new stabilization point takes the
        history of the old point of its group nearest to it in the current configuration
        (:func:`match_points`).

        Cells across a crack: the hooks' ``reference_cells`` (:mod:`spg.explicit.effects`) may
        leave source-mesh cells out of the new reference (the failure effect leaves out the
        cells across its broken bonds and those of its free mass points); the new reference is
        then built on the kept cells and the left-out cells' material is carried by their
        vertices (:func:`spg.geometry.cut.cut_reference`; ``carried`` holds it from then on),
        so every particle keeps a nodal domain and the integration points keep their number
        and grouping. While no cell is left out this is the plain rebuild on the whole mesh.

        If the new reference cannot be built (an inverted or degenerate deformed mesh, or
        shape functions that fail where the deformed boundary is no longer convex) the body
        is left unchanged and the error (``InputError`` / ``ValueError``) is raised.

        After a successful reset ``last_point_map`` is the point map new -> old (the identity
        where no point carries history of its own) and the hooks' ``reset(body, remap)`` run
        with a :class:`PointRemap`.
        """
        if self.last is None:
            raise InputError("reset needs a committed force evaluation")
        x = self.positions(d)
        F = self.last["F"]
        nm = self.n_material_points
        Fa = np.empty_like(self.F_acc)
        nbx.compose(np.ascontiguousarray(F[:nm]), self.F_acc, Fa)
        old = self.points
        # current positions of the old points, relative to their particle (first order in F)
        rel_old = np.einsum("pij,pj->pi", F[:, : self.dim, : self.dim], old.x - self.cloud.X[old.parent])
        saved = dict(self.__dict__)
        old_cloud = self.cloud
        keep = self._reference_cells()  # outside the try: a bad hook is an error, not a failed reset
        try:
            carried = getattr(self, "carried", None)
            if keep is None and carried is None:
                cloud = ParticleCloud.from_arrays(x, self.cloud.cells, self.cloud.cell_type)
            else:  # cells left out across a crack: their material is carried by their vertices
                if keep is None:
                    keep = np.ones(self.cloud.cells.shape[0], dtype=bool)
                Fp = self.particle_average(np.ascontiguousarray(F[: self.n_cons]))[:, : self.dim, : self.dim]
                cloud, self.carried = cut_reference(self.cloud, x, keep, Fp, carried)
            if self.frames is not None:  # the adaptive kernel: frames turn with the material
                from ..approximation.frames import corotated_frames
                from ..approximation.neighbors import dilation_vector

                Fp = self.particle_average(np.ascontiguousarray(Fa[: self.n_cons]))
                self.frames = corotated_frames(cloud, Fp[:, : self.dim, : self.dim],
                                               dilation_vector(self.options.dilation, self.dim))
            self.set_reference(cloud)
            new = self.points
            if (new.n_points != old.n_points or not np.array_equal(new.stab_ptr, old.stab_ptr)
                    or not np.array_equal(new.cons_ptr, old.cons_ptr)):
                raise InputError(f"reference reset changed the integration points "
                                 f"({old.n_points} -> {new.n_points} or their grouping)")
        except (InputError, ValueError):
            self.__dict__.clear()
            self.__dict__.update(saved)  # the body is unchanged when a reset fails
            raise
        perm = None
        if nm > self.n_cons or self.stabilization.carries_history:  # stabilization points carry history
            perm = match_points(rel_old, new.x - cloud.X[new.parent], new.n_consistency, new.stab_ptr)
        if nm > self.n_cons:
            Fa = Fa[perm]
            self.state = {k: v[perm] for k, v in self.state.items()}
        if self.stabilization.carries_history:
            self.stabilization.remap(F, perm, self.points.anchor, self.n_cons)
        self.F_acc = np.ascontiguousarray(Fa)
        self.last = None
        self.last_point_map = np.arange(new.n_points) if perm is None else perm
        if self.hooks:
            remap = PointRemap(self.last_point_map, old, new, old_cloud, cloud)
            for h in self.hooks:
                fn = hook(h, "reset")
                if fn is not None:
                    fn(self, remap)


#: largest relative defect of ``w_c grad_c = sum_s w_s grad_s`` taken as round-off (SCNI: about 1e-15)
MEAN_ROW_RTOL = 1e-10


def consistency_rows_are_means(points) -> bool:
    """Whether every group's consistency gradient row is the weighted mean of its
    stabilization rows, ``w_c grad Psi_J(x_c) = sum_s w_s grad Psi_J(x_s)`` for all J, to
    :data:`MEAN_ROW_RTOL` (one consistency point and at least one stabilization point per group,
    one gradient family). Smoothing schemes have it by the divergence theorem (the sub-cells tile
    the nodal domain, their inner faces cancel); point rules do not. Read off the seam's
    arrays, so a scheme needs no flag for it."""
    nc = points.n_consistency
    if points.petrov or points.n_points == nc or points.n_groups != nc:
        return False
    out = np.empty(points.n_groups)
    nbx.mean_row_defect(points.indptr, points.indices, points.trial, points.weight, points.cons_ptr,
                        points.stab_ptr, nc, out)
    return bool(np.all(out >= 0.0) and out.max() <= MEAN_ROW_RTOL)


def match_points(rel_old: np.ndarray, rel_new: np.ndarray, n_cons: int, stab_ptr: np.ndarray) -> np.ndarray:
    """Index map ``new point -> old point`` pairing the stabilization points of every group by
    position (``rel_*``: (P, d) positions relative to the parent particle, old ones moved to the
    current configuration); consistency points map to themselves. Groups of equal size ``s``:
    nearest old point per new point, and an optimal assignment where that is not one-to-one."""
    from scipy.optimize import linear_sum_assignment

    P = rel_new.shape[0]
    perm = np.arange(P)
    sizes = np.diff(stab_ptr)
    for s in np.unique(sizes):
        if s <= 1:
            continue
        g = np.flatnonzero(sizes == s)
        idx = n_cons + stab_ptr[g][:, None] + np.arange(s)[None, :]  # (G, s)
        a, b = rel_new[idx], rel_old[idx]
        dist = np.linalg.norm(a[:, :, None, :] - b[:, None, :, :], axis=-1)  # (G, new, old)
        near = np.argmin(dist, axis=2)
        ok = np.all(np.sort(near, axis=1) == np.arange(s)[None, :], axis=1)
        for k in np.flatnonzero(~ok):
            near[k] = linear_sum_assignment(dist[k])[1]
        perm[idx] = np.take_along_axis(idx, near, axis=1)
    return perm


def _replace_rows(M, rows: np.ndarray, R):
    """CSR matrix M with rows ``rows`` replaced by the rows of R."""
    import scipy.sparse as sp

    keep = np.ones(M.shape[0], dtype=bool)
    keep[rows] = False
    D = sp.diags(keep.astype(float)) @ M
    P = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(M.shape[0], rows.size))
    out = (D + P @ R).tocsr()
    out.eliminate_zeros()
    out.sort_indices()
    return out


def _nonadmissible(exc: InputError) -> InputError:
    return InputError(f"inadmissible deformation: {exc}")


__all__ = ["Body", "PointRemap", "STAB_READINGS", "consistency_rows_are_means", "match_points"]
