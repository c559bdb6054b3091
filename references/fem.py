"""scikit-fem reference solutions with the same boundary conditions as SPG.

Main entry points
-----------------
* :func:`solve_cantilever_fe` - 2D Timoshenko cantilever (P1, P2, Q1, Q2).
* :func:`solve_slab_fe` - 3D plane-strain slab (hexahedra Q1/Q2, tetrahedra
  P1/P2).
* :func:`solve_elasticity_fe` - generic Dirichlet / traction linear elasticity
  solve (used by the two above and by the patch tests).
* :func:`fe_linear_elasticity` - basis and stiffness matrix only.
* :func:`elasticity_stiffness`, :func:`mass_matrix` - the one stiffness and mass
  assembler of :mod:`references` (also used by :mod:`references.modal` and
  :mod:`references.rayleigh`).

Every solve returns an :class:`FESolution`, which evaluates the discrete
displacement and strain at *arbitrary* points (own element location and
inverse isoparametric map, basis functions of the scikit-fem element), so the
FE error can be measured with the same background quadrature
(:mod:`references.errors`) as a meshfree solution.

Boundary conditions of the cantilever (Augarde & Deeks 2008; docs/method.md section 10): the exact
analytic displacement is interpolated at *all* DOF locations of the edge
``x = 0`` (vertex and, for P2/Q2, edge-midpoint DOFs), the exact parabolic
traction is integrated on the facets ``x = L`` with a facet basis, the top and
bottom edges are free.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

import skfem
from skfem import (Basis, BilinearForm, ElementVector, FacetBasis, LinearForm, asm, condense,
                   solve)
from skfem.helpers import dot
from skfem.models.elasticity import linear_elasticity

from .materials import model_lame, voigt_elasticity
from .errors import relative_errors, strain_to_voigt

__all__ = [
    "ELEMENTS_2D",
    "ELEMENTS_3D",
    "FESolution",
    "structured_mesh",
    "fe_linear_elasticity",
    "solve_elasticity_fe",
    "solve_cantilever_fe",
    "solve_slab_fe",
]

#: element name -> (mesh class, scalar element class), 2D
ELEMENTS_2D = {
    "P1": (skfem.MeshTri, skfem.ElementTriP1),
    "P2": (skfem.MeshTri, skfem.ElementTriP2),
    "Q1": (skfem.MeshQuad, skfem.ElementQuad1),
    "Q2": (skfem.MeshQuad, skfem.ElementQuad2),
}

#: element name -> (mesh class, scalar element class), 3D
ELEMENTS_3D = {
    "P1": (skfem.MeshTet, skfem.ElementTetP1),
    "P2": (skfem.MeshTet, skfem.ElementTetP2),
    "Q1": (skfem.MeshHex, skfem.ElementHex1),
    "Q2": (skfem.MeshHex, skfem.ElementHex2),
}


def _element_table(dim: int) -> dict:
    if dim == 2:
        return ELEMENTS_2D
    if dim == 3:
        return ELEMENTS_3D
    raise ValueError(f"dim must be 2 or 3, got {dim}")


def structured_mesh(element: str, lower, upper, cells) -> skfem.Mesh:
    """Uniform tensor-product mesh of a box for a named element.

    Parameters
    ----------
    element : {"P1", "P2", "Q1", "Q2"}
        Element family; triangles / tetrahedra are obtained by splitting each
        square / cube (``MeshTri.init_tensor``: one diagonal per square;
        ``MeshTet.init_tensor``: the scikit-fem cube subdivision).
    lower, upper : array_like, shape (d,)
        Box corners [length], d in {2, 3}.
    cells : sequence of int, length d
        Number of cells per axis.

    Returns
    -------
    skfem.Mesh
        Linear (affine or bilinear/trilinear) mesh.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    mesh_cls, _ = _element_table(lower.size)[element]
    axes = [np.linspace(lower[k], upper[k], int(cells[k]) + 1) for k in range(lower.size)]
    return mesh_cls.init_tensor(*axes)


def elasticity_stiffness(basis, E: float, nu: float, plane: Optional[str] = None):
    """Stiffness matrix of isotropic linear elasticity on a vector scikit-fem basis.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector basis (``ElementVector``) of a 2D or 3D mesh; its quadrature is used.
    E : float
        Young's modulus [force/length^2].
    nu : float
        Poisson's ratio [-].
    plane : {"stress", "strain"} or None
        2D assumption (required in 2D); ignored in 3D.

    Returns
    -------
    K : scipy.sparse.csr_matrix, shape (basis.N, basis.N)
        ``int (2 mu eps(u) + lam tr(eps(u)) I) : eps(v)`` [force/length].
    """
    dim = basis.mesh.dim()
    if dim == 2 and plane not in ("stress", "strain"):
        raise ValueError(f"plane must be 'stress' or 'strain' in 2D, got {plane!r}")
    lam, mu = model_lame(E, nu, plane if dim == 2 else None)
    return asm(linear_elasticity(lam, mu), basis).tocsr()


def mass_matrix(basis, rho: float = 1.0, lumped: bool = False):
    """Mass matrix ``int rho u . v`` on a vector basis; ``lumped``: its row sums on the diagonal.

    Row-sum lumping is positive only for linear elements (P1, Q1); the caller decides.
    """
    @BilinearForm
    def mass_form(u, v, w):
        return rho * dot(u, v)

    M = asm(mass_form, basis).tocsr()
    if lumped:
        M = sp.diags(np.asarray(M.sum(axis=1)).ravel()).tocsr()
    return M


def _scalar_element(element, dim: int):
    if isinstance(element, str):
        return _element_table(dim)[element][1]()
    if isinstance(element, type):
        return element()
    return element


def _default_intorder(selem) -> int:
    """Full Gauss integration of the stiffness.

    Simplices: scikit-fem's default ``2 * maxdeg`` (exact on affine cells).
    Quadrilaterals / hexahedra: ``2 p`` with ``p`` the degree per direction,
    i.e. (p + 1)^d Gauss points (2 x 2 (x 2) for Q1, 3 x 3 (x 3) for Q2), exact
    for the stiffness of affine (box) cells.  scikit-fem's default would use the
    *total* degree (``maxdeg = d p``), e.g. 7^3 points for Q2 hexahedra.
    """
    refdom = selem.refdom
    if refdom in (skfem.refdom.RefQuad, skfem.refdom.RefHex):
        p = selem.maxdeg // refdom.dim()
        return 2 * p
    return 2 * selem.maxdeg


def fe_linear_elasticity(mesh: skfem.Mesh, element, E: float, nu: float,
                         plane: Optional[str] = "stress",
                         intorder: Optional[int] = None):
    """Vector basis and stiffness matrix of isotropic linear elasticity.

    Parameters
    ----------
    mesh : skfem.Mesh
        2D or 3D mesh.
    element : str or skfem.Element
        Element name (see :data:`ELEMENTS_2D`, :data:`ELEMENTS_3D`) or a
        *scalar* scikit-fem element; it is wrapped in ``ElementVector``.
    E : float
        Young's modulus [force/length^2].
    nu : float
        Poisson's ratio [-].
    plane : {"stress", "strain"} or None
        2D assumption (plane stress uses ``lambda* = 2 lambda mu/(lambda+2 mu)``);
        ignored in 3D.
    intorder : int, optional
        Quadrature order of the stiffness (default: full Gauss integration,
        see :func:`_default_intorder`).

    Returns
    -------
    basis : skfem.CellBasis
        Vector basis, ``basis.N`` DOFs.
    K : scipy.sparse.csr_matrix, shape (N, N)
        Stiffness matrix [force/length].
    """
    dim = mesh.dim()
    se = _scalar_element(element, dim)
    basis = Basis(mesh, ElementVector(se),
                  intorder=_default_intorder(se) if intorder is None else intorder)
    K = elasticity_stiffness(basis, E, nu, plane)
    return basis, K


# ---------------------------------------------------------------------------
# point evaluation
# ---------------------------------------------------------------------------
class _PointEvaluator:
    """Locate points in a linear skfem mesh and evaluate a vector FE field.

    The geometry is the linear mesh (``mesh.doflocs``/``mesh.t`` with the
    mesh's own element, P1/Q1/Hex1/TetP1); reference coordinates are found by
    Newton iteration of the isoparametric map (one step for simplices), the
    field uses ``lbasis`` of the scalar element and ``grad = J^-T grad_ref``.
    """

    _TOL = 1e-10

    def __init__(self, basis: skfem.CellBasis, u: np.ndarray):
        mesh = basis.mesh
        self.dim = mesh.dim()
        self.p = np.asarray(mesh.doflocs, dtype=float)          # (d, nv)
        self.t = np.asarray(mesh.t)                             # (nloc, nel)
        self.geom = mesh.elem()                                 # linear element
        self.simplex = self.t.shape[0] == self.dim + 1
        self.elem = basis.elem.elem                             # scalar element
        sbasis = basis.split_bases()[0]
        self.edofs = np.asarray(sbasis.element_dofs)            # (nbf, nel)
        idx = basis.split_indices()
        self.coef = np.stack([np.asarray(u)[ix] for ix in idx])  # (d, Nscalar)
        centroids = self.p[:, self.t].mean(axis=1).T
        self.tree = cKDTree(centroids)
        self.nel = self.t.shape[1]
        if self.simplex:
            self.X0 = np.full(self.dim, 1.0 / (self.dim + 1))
            # affine map x = A X + b with A = [p1 - p0, p2 - p0, ...]
            v = self.p[:, self.t]                                # (d, nloc, nel)
            self._b = v[:, 0, :].T                               # (nel, d)
            A = np.moveaxis(v[:, 1:, :] - v[:, :1, :], 2, 0)     # (nel, d, d)
            self._A = A
            self._invA = np.linalg.inv(A)
        else:
            self.X0 = np.full(self.dim, 0.5)
        self._cache = None

    # geometry -------------------------------------------------------------
    def _map(self, X, cells):
        """x = F(X) and J = dF/dX, shapes (d, n) and (d, d, n)."""
        d, n = X.shape
        x = np.zeros((d, n))
        J = np.zeros((d, d, n))
        for i in range(self.t.shape[0]):
            phi, dphi = self.geom.lbasis(X, i)
            pi = self.p[:, self.t[i, cells]]                    # (d, n)
            x += pi * phi
            J += pi[:, None, :] * dphi[None, :, :]
        return x, J

    def _inverse(self, x, cells):
        """Reference coordinates of x (d, n) in elements cells (n,)."""
        n = x.shape[1]
        if self.simplex:
            return np.einsum("nij,jn->in", self._invA[cells], x - self._b[cells].T)
        X = np.repeat(self.X0[:, None], n, axis=1)
        for _ in range(25):
            F, J = self._map(X, cells)
            dX = np.linalg.solve(np.moveaxis(J, 2, 0), (x - F).T[:, :, None])[:, :, 0].T
            # keep far-away candidates (rejected later anyway) in the region
            # where the bilinear / trilinear map of a sane cell is regular
            X = np.clip(X + dX, -1.0, 2.0)
            # reference coordinates are O(1): 1e-12 is well above round-off
            if np.max(np.abs(dX)) < 1e-12:
                break
        return X

    def _violation(self, X):
        if self.simplex:
            v = np.maximum(-X.min(axis=0), X.sum(axis=0) - 1.0)
        else:
            v = np.maximum(-X.min(axis=0), X.max(axis=0) - 1.0)
        return np.maximum(v, 0.0)

    def locate(self, x):
        """Element index (n,) and reference coordinates (d, n) of points x (n, d).

        The nearest element centroid is tried first; points not inside it are
        tested against the next nearest candidates.  Points outside the mesh
        are assigned to the candidate they violate least (polynomial
        extrapolation).  The result for the last point set is cached, so a
        displacement call followed by a strain call locates only once.
        """
        x = np.asarray(x, dtype=float)
        if (self._cache is not None and self._cache[0].shape == x.shape
                and np.array_equal(self._cache[0], x)):
            return self._cache[1], self._cache[2]
        xt = x.T
        _, cells = self.tree.query(x, k=1, workers=-1)
        cells = np.asarray(cells, dtype=np.int64)
        X = self._inverse(xt, cells)
        viol = self._violation(X)
        bad = np.nonzero(viol > self._TOL)[0]
        if bad.size:
            k = min(self.nel, 6 * (self.dim + 1) if self.simplex else 3 ** self.dim)
            _, cand = self.tree.query(x[bad], k=k, workers=-1)
            cand = np.asarray(cand, dtype=np.int64).reshape(bad.size, k)
            best_v = viol[bad].copy()
            for j in range(1, k):
                todo = np.nonzero(best_v > self._TOL)[0]
                if todo.size == 0:
                    break
                pts = bad[todo]
                Xj = self._inverse(xt[:, pts], cand[todo, j])
                vj = self._violation(Xj)
                better = vj < best_v[todo]
                bi = pts[better]
                cells[bi] = cand[todo[better], j]
                X[:, bi] = Xj[:, better]
                best_v[todo[better]] = vj[better]
        self._cache = (x.copy(), cells, X)
        return cells, X

    # fields ---------------------------------------------------------------
    def evaluate(self, x, want_grad=True):
        """Values (n, d) and gradients (n, d, d) [du_i/dx_j] at points x (n, d)."""
        cells, X = self.locate(x)
        n = cells.size
        if want_grad:
            if self.simplex:
                invJ = self._invA[cells]                         # (n, d, d): dX/dx
            else:
                _, J = self._map(X, cells)
                invJ = np.linalg.inv(np.moveaxis(J, 2, 0))
        val = np.zeros((n, self.dim))
        grad = np.zeros((n, self.dim, self.dim)) if want_grad else None
        for j in range(self.edofs.shape[0]):
            phi, dphi = self.elem.lbasis(X, j)                  # (n,), (d, n)
            c = self.coef[:, self.edofs[j, cells]].T            # (n, d)
            val += c * phi[:, None]
            if want_grad:
                g = np.einsum("nba,bn->na", invJ, dphi)         # (n, d)
                grad += c[:, :, None] * g[:, None, :]
        return val, grad


@dataclass
class FESolution:
    """A solved scikit-fem elasticity problem with point evaluation.

    Attributes
    ----------
    mesh : skfem.Mesh
    basis : skfem.CellBasis
        Vector basis.
    u : ndarray, shape (ndofs,)
        DOF vector [length].
    element : str
        Element name ("P1", "P2", "Q1", "Q2") or the element class name.
    h : float or None
        Cell size [length] of the structured mesh.
    timings : dict
        Wall times [s]: ``setup`` (mesh, bases, DOF sets), ``assembly``
        (stiffness and load), ``solve`` (condensation and sparse direct solve).
    exact : object or None
        Reference solution the problem was built from (for :meth:`errors`).
    C : ndarray or None
        Voigt elasticity matrix, shape (3, 3) or (6, 6) [force/length^2].
    """

    mesh: skfem.Mesh
    basis: skfem.CellBasis
    u: np.ndarray
    element: str
    h: Optional[float] = None
    timings: dict = field(default_factory=dict)
    exact: object = None
    C: Optional[np.ndarray] = None

    def __post_init__(self):
        self._evaluator = _PointEvaluator(self.basis, self.u)

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return self.mesh.dim()

    @property
    def ndofs(self) -> int:
        """Number of DOFs (all components, including constrained ones)."""
        return int(self.basis.N)

    @property
    def nnodes(self) -> int:
        """Number of mesh vertices."""
        return int(self.mesh.nvertices)

    def nodal_displacement(self) -> np.ndarray:
        """Displacement at the mesh vertices, shape (nnodes, d) [length]."""
        idx = self.basis.split_indices()
        return np.stack([self.u[ix][: self.nnodes] for ix in idx], axis=1)

    def displacement(self, points: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Discrete displacement at arbitrary points.

        Parameters
        ----------
        points : ndarray, shape (P, d)
            Points inside (or on the boundary of) the mesh [length].
        chunk : int
            Points per evaluation batch (bounds memory).

        Returns
        -------
        ndarray, shape (P, d)
            Displacement [length].
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty((points.shape[0], self.dim))
        for s in range(0, points.shape[0], chunk):
            out[s:s + chunk] = self._evaluator.evaluate(points[s:s + chunk], want_grad=False)[0]
        return out

    def gradient(self, points: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Displacement gradient ``du_i/dx_j``, shape (P, d, d) [-]."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty((points.shape[0], self.dim, self.dim))
        for s in range(0, points.shape[0], chunk):
            out[s:s + chunk] = self._evaluator.evaluate(points[s:s + chunk])[1]
        return out

    def strain(self, points: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Small strain ``sym(grad u)`` at arbitrary points.

        Parameters
        ----------
        points : ndarray, shape (P, d)
            Points [length].

        Returns
        -------
        ndarray, shape (P, d, d)
            Symmetric strain tensor, tensorial shear [-].
        """
        g = self.gradient(points, chunk)
        return 0.5 * (g + np.swapaxes(g, 1, 2))

    @property
    def tip_deflection(self) -> float:
        """``u_y`` at the centre of the loaded end ``(L, 0)`` (3D: ``(L, 0, W/2)``)."""
        if self.exact is None:
            raise AttributeError("tip deflection needs the reference problem")
        pt = 0.5 * (np.asarray(self.exact.lower) + np.asarray(self.exact.upper))
        pt[0] = self.exact.upper[0]
        return float(self.displacement(pt[None, :])[0, 1])

    def errors(self, points: np.ndarray, weights: np.ndarray) -> dict:
        """Relative L2 and energy errors on a background rule.

        See :func:`references.errors.relative_errors`.
        """
        return relative_errors(self.displacement, self.strain, self.exact, self.C,
                               points, weights)

    def errors_element_quadrature(self, intorder: int = 8) -> dict:
        """Same error norms, integrated with the FE mesh's own Gauss rule.

        Independent cross-check of the background integration and the point
        evaluation (only meaningful for FE, never for meshfree solutions).

        Parameters
        ----------
        intorder : int
            Polynomial order integrated exactly per element.
        """
        b = Basis(self.mesh, self.basis.elem, intorder=intorder)
        uh = b.interpolate(self.u)
        x = np.asarray(b.global_coordinates())              # (d, nel, nq)
        d = self.dim
        pts = x.reshape(d, -1).T
        u_ex = self.exact.displacement(pts).T.reshape(x.shape)
        e_ex = self.exact.strain(pts)
        du = np.asarray(uh) - u_ex
        g = uh.grad                                           # (d, d, nel, nq)
        e_h = 0.5 * (g + np.swapaxes(g, 0, 1))
        e_h = np.moveaxis(e_h.reshape(d, d, -1), 2, 0)
        de = strain_to_voigt(e_h) - strain_to_voigt(e_ex)
        ev = strain_to_voigt(e_ex)
        dx = b.dx.ravel()
        s = [dx @ np.sum(du.reshape(d, -1) ** 2, axis=0),
             dx @ np.sum(u_ex.reshape(d, -1) ** 2, axis=0),
             dx @ np.einsum("qi,ij,qj->q", de, self.C, de),
             dx @ np.einsum("qi,ij,qj->q", ev, self.C, ev)]
        s = np.sqrt(s)
        return {"l2": s[0] / s[1], "energy": s[2] / s[3]}


# ---------------------------------------------------------------------------
# generic solver
# ---------------------------------------------------------------------------
def _facet_indicator(mesh, where):
    if where is None:
        return np.zeros(0, dtype=np.int64)
    if isinstance(where, str) and where == "boundary":
        return mesh.boundary_facets()
    if callable(where):
        return mesh.facets_satisfying(where, boundaries_only=True)
    return np.asarray(where, dtype=np.int64)


def solve_elasticity_fe(mesh: skfem.Mesh, element, E: float, nu: float,
                        plane: Optional[str] = "stress", *,
                        dirichlet=None,
                        displacement: Optional[Callable] = None,
                        traction_facets=None,
                        traction: Optional[Callable] = None,
                        zero_components=(),
                        exact=None, h: Optional[float] = None,
                        intorder: Optional[int] = None,
                        traction_intorder: Optional[int] = None,
                        timings: Optional[dict] = None) -> FESolution:
    """Static linear elasticity with Dirichlet and traction data, no body force.

    Parameters
    ----------
    mesh : skfem.Mesh
        2D or 3D linear mesh.
    element : str or skfem.Element
        Element name or scalar scikit-fem element.
    E, nu : float
        Young's modulus [force/length^2] and Poisson ratio [-].
    plane : {"stress", "strain"} or None
        2D assumption, ignored in 3D.
    dirichlet : "boundary", callable or array of facet indices, optional
        Facets whose DOFs get the prescribed ``displacement`` (all components,
        interpolated at every DOF location on those facets).  A callable
        receives facet midpoints, shape (d, nf), and returns a bool mask.
    displacement : callable, optional
        ``displacement(points (P, d)) -> (P, d)`` [length].
    traction_facets : "boundary", callable or array, optional
        Facets with a prescribed traction.
    traction : callable, optional
        ``traction(points (P, d), normals (P, d)) -> (P, d)``
        [force/length^2].
    zero_components : sequence of (facets, component)
        Extra homogeneous constraints, e.g. ``[(z_faces, 2)]`` for rollers.
    exact : object, optional
        Reference solution stored in the result (for errors, tip deflection).
    h : float, optional
        Mesh size stored in the result.
    intorder, traction_intorder : int, optional
        Quadrature orders of the stiffness and of the traction load.
    timings : dict, optional
        Pre-existing timing entries (e.g. mesh generation), extended in place.

    Returns
    -------
    FESolution
    """
    timings = {} if timings is None else dict(timings)
    t0 = time.perf_counter()
    dim = mesh.dim()
    selem = _scalar_element(element, dim)
    velem = ElementVector(selem)
    if intorder is None:
        intorder = _default_intorder(selem)
    basis = Basis(mesh, velem, intorder=intorder)
    comp_idx = basis.split_indices()
    comp_of = np.empty(basis.N, dtype=np.int64)
    for c, ix in enumerate(comp_idx):
        comp_of[ix] = c

    x0 = np.zeros(basis.N)
    D = []
    if dirichlet is not None:
        fac = _facet_indicator(mesh, dirichlet)
        ddofs = basis.get_dofs(facets=fac).all()
        if displacement is None:
            raise ValueError("dirichlet facets given without a displacement")
        locs = basis.doflocs[:, ddofs].T
        vals = np.asarray(displacement(locs))
        x0[ddofs] = vals[np.arange(ddofs.size), comp_of[ddofs]]
        D.append(ddofs)
    for where, comp in zero_components:
        fac = _facet_indicator(mesh, where)
        zd = basis.get_dofs(facets=fac).all()
        zd = zd[comp_of[zd] == comp]
        x0[zd] = 0.0
        D.append(zd)
    # zero-component constraints are applied after the Dirichlet values and
    # win on shared DOFs (the exact fields used here vanish there anyway)
    D = np.unique(np.concatenate(D)) if D else np.zeros(0, dtype=np.int64)

    fbasis = None
    if traction_facets is not None and traction is not None:
        tfac = _facet_indicator(mesh, traction_facets)
        fk = {} if traction_intorder is None else {"intorder": traction_intorder}
        if not fk:
            fk = {"intorder": selem.maxdeg + 4}
        fbasis = FacetBasis(mesh, velem, facets=tfac, **fk)
    timings["setup"] = timings.get("setup", 0.0) + time.perf_counter() - t0

    t0 = time.perf_counter()
    K = elasticity_stiffness(basis, E, nu, plane)
    f = np.zeros(basis.N)
    if fbasis is not None:
        @LinearForm
        def load(v, w):
            xq = w.x.reshape(dim, -1).T
            nq = w.n.reshape(dim, -1).T
            tq = np.asarray(traction(xq, nq)).T.reshape(w.x.shape)
            return dot(tq, v)

        f = asm(load, fbasis)
    timings["assembly"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if D.size:
        u = solve(*condense(K, f, x=x0, D=D))
    else:
        u = solve(K, f)
    timings["solve"] = time.perf_counter() - t0

    C = voigt_elasticity(E, nu, plane, dim)
    name = element if isinstance(element, str) else type(selem).__name__
    return FESolution(mesh=mesh, basis=basis, u=u, element=name, h=h,
                      timings=timings, exact=exact, C=C)


# ---------------------------------------------------------------------------
# cantilever and slab
# ---------------------------------------------------------------------------
def _cells(extent, h, ratio=None):
    n = np.rint(np.asarray(extent, dtype=float) / h).astype(int)
    if np.any(n < 1) or not np.allclose(n * h, extent, rtol=1e-9, atol=1e-12):
        raise ValueError(f"h = {h} does not divide the box {extent}")
    if ratio is not None and n[0] * ratio[1] != n[1] * ratio[0]:
        raise ValueError(f"cells {tuple(n)} do not have the ratio {ratio}")
    return n


def solve_cantilever_fe(beam, element: str = "Q1", h: float = 1.5,
                        ratio=(4, 1)) -> FESolution:
    """FE solution of the Timoshenko cantilever with the benchmark BCs.

    Parameters
    ----------
    beam : references.cantilever.TimoshenkoBeam
        Problem data (plane stress or strain).
    element : {"P1", "P2", "Q1", "Q2"}
        Triangles are the squares of the ``Q`` mesh split along one diagonal.
    h : float
        Square cell size [length]; ``h = 1.5`` gives 32 x 8 cells for the
        48 x 12 beam.
    ratio : tuple of int
        Required ``nx : ny`` of the cell counts (4:1 for the standard beam).

    Returns
    -------
    FESolution
        With ``exact = beam`` and ``C = beam.elasticity()``.

    Notes
    -----
    BCs: exact displacement at every DOF of the edge ``x = 0``; exact traction
    ``sigma(L, y) n`` on ``x = L`` (facet basis); top and bottom free.
    """
    t0 = time.perf_counter()
    lower, upper = beam.lower, beam.upper
    cells = _cells(upper - lower, h, ratio)
    mesh = structured_mesh(element, lower, upper, cells)
    setup = time.perf_counter() - t0
    L = beam.L
    tol = 1e-9 * L
    return solve_elasticity_fe(
        mesh, element, beam.E, beam.nu, beam.plane,
        dirichlet=lambda x: np.abs(x[0]) < tol,
        displacement=beam.displacement,
        traction_facets=lambda x: np.abs(x[0] - L) < tol,
        traction=beam.traction,
        exact=beam, h=h, timings={"setup": setup})


def solve_slab_fe(slab, element: str = "Q1", h: float = 1.5) -> FESolution:
    """FE solution of the 3D plane-strain slab.

    Parameters
    ----------
    slab : references.cantilever.TimoshenkoSlab
        Problem data; box ``[0, L] x [-D/2, D/2] x [0, W]``.
    element : {"Q1", "Q2", "P1", "P2"}
        Hexahedra (Q) or tetrahedra (P, each cube split by scikit-fem).
    h : float
        Cube cell size [length]; it must divide L, D and W.

    Returns
    -------
    FESolution
        3D, with ``exact = slab`` and ``C = slab.elasticity()`` (6 x 6).

    Notes
    -----
    BCs: ``u_z = 0`` on ``z = 0`` and ``z = W`` (rollers), exact displacement
    on ``x = 0``, exact traction on ``x = L``, faces ``y = +-D/2`` free.
    """
    t0 = time.perf_counter()
    lower, upper = slab.lower, slab.upper
    cells = _cells(upper - lower, h)
    mesh = structured_mesh(element, lower, upper, cells)
    setup = time.perf_counter() - t0
    L, W = slab.beam.L, slab.W
    tol = 1e-9 * L
    return solve_elasticity_fe(
        mesh, element, slab.beam.E, slab.beam.nu, None,
        dirichlet=lambda x: np.abs(x[0]) < tol,
        displacement=slab.displacement,
        traction_facets=lambda x: np.abs(x[0] - L) < tol,
        traction=slab.traction,
        zero_components=[(lambda x: (np.abs(x[2]) < tol) | (np.abs(x[2] - W) < tol), 2)],
        exact=slab, h=h, timings={"setup": setup})
