"""A material defined outside :mod:`spg`: a compressible neo-Hookean solid registered with
:data:`spg.materials.MATERIALS` and used by statics, the explicit engine and a scene.

Facts used:

* compressible neo-Hookean (Kirchhoff) ``tau = mu (b - I) + lambda ln J I``, ``b = F F^T``:
  uniaxial stretch ``F = diag(s, 1, 1)`` gives ``tau_11 = mu (s^2 - 1) + lambda ln s``,
  ``tau_22 = tau_33 = lambda ln s``; simple shear ``F = I + g e1 e2^T`` (``J = 1``) gives
  ``tau = mu [[g^2, g, 0], [g, 0, 0], [0, 0, 0]]``; a rigid rotation gives ``b = I``, ``J = 1``:
  zero stress;
* at small strain ``tau = 2 mu eps + lambda tr(eps) I + O(|eps|^2)``: the isotropic tangent of
  ``(lambda, mu)``, i.e. ``LinearElastic``'s with the same Lame parameters;
* linear statics sees only ``elasticity(dim)``: with the same Lame parameters the stiffness is
  LinearElastic's (plane strain) bit for bit, and the linear patch test passes to round-off.

The protocol is documented in :mod:`spg.materials.base`.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl

import spg
from spg.core import schema
from spg.core.errors import InputError
from spg.core.schema import Key
from spg.explicit.body import Body
from spg.explicit.job import Job
from spg.materials import MATERIALS, Material

NAME = "neo_hookean_plugin_test"
E, NU, RHO = 200e9, 0.3, 8000.0
LAM, MU = spg.LinearElastic(E, NU).lame  # the same floats as LinearElastic's


class NeoHookean(Material):
    """Compressible neo-Hookean solid: ``tau = mu (b - I) + lam ln J I`` (Kirchhoff, stress unit).

    No history, no effects; numpy only.
    """

    SCENE_KEYS = (
        Key("mu", "real", required=True, lo=0.0, lo_open=True, doc="shear modulus (stress unit)"),
        Key("lam", "real", required=True, doc="Lame's first parameter (stress unit)"),
    )

    def __init__(self, mu: float, lam: float):
        if not mu > 0.0 or not lam + 2.0 * mu / 3.0 > 0.0:
            raise InputError(f"neo-Hookean needs mu > 0 and a positive bulk modulus, got mu={mu!r}, lam={lam!r}")
        self.mu = float(mu)
        self.lam = float(lam)

    def elastic_moduli(self):
        return self.lam, self.mu

    def update(self, F, state, dt=0.0, effects=frozenset()):
        self.check_effects(effects)
        F = np.asarray(F, dtype=float)
        J = np.linalg.det(F)
        bad = np.flatnonzero(~(J > 0.0) | ~np.isfinite(J))
        if bad.size:
            raise InputError(f"deformation gradient at point {int(bad[0])} is not admissible (det F <= 0)")
        b = np.einsum("pik,pjk->pij", F, F)
        I = np.eye(3)
        tau = self.mu * (b - I) + (self.lam * np.log(J))[:, None, None] * I
        return tau, dict(state), np.zeros(F.shape[0])


@pytest.fixture(autouse=True, scope="module")
def registered():
    MATERIALS.register(NAME)(NeoHookean)
    yield
    MATERIALS.unregister(NAME)


def nh():
    return NeoHookean(MU, LAM)


# -- the plugin lives outside spg and is found by name ---------------------------------------

def test_plugin_is_defined_outside_spg_and_registered():
    assert not NeoHookean.__module__.startswith("spg")
    assert MATERIALS.get(NAME) is NeoHookean and NeoHookean.name == NAME
    assert NAME in MATERIALS.names() and MATERIALS.names()[:3] == ("elastic", "j2", "johnson_cook")
    with pytest.raises(InputError, match="already registered"):
        MATERIALS.register(NAME)(type("Other", (NeoHookean,), {}))
    with pytest.raises(InputError, match="material.model = 'nope' is not allowed"):
        MATERIALS.get("nope")


# -- closed forms ------------------------------------------------------------------------------

def test_uniaxial_stretch_and_simple_shear_closed_form():
    s = np.array([0.7, 0.95, 1.0, 1.05, 1.6])
    F = np.tile(np.eye(3), (len(s), 1, 1))
    F[:, 0, 0] = s
    tau, state, dw = nh().update(F, {}, 0.0)
    assert state == {} and np.all(dw == 0.0)
    ref = np.zeros_like(tau)
    ref[:, 0, 0] = MU * (s ** 2 - 1.0) + LAM * np.log(s)
    ref[:, 1, 1] = ref[:, 2, 2] = LAM * np.log(s)
    assert np.abs(tau - ref).max() <= 1e-15 * MU * 10

    g = np.array([-0.5, 0.01, 0.3, 2.0])
    F = np.tile(np.eye(3), (len(g), 1, 1))
    F[:, 0, 1] = g
    tau, _, _ = nh().update(F, {}, 0.0)
    ref = np.zeros_like(tau)
    ref[:, 0, 0] = MU * g ** 2
    ref[:, 0, 1] = ref[:, 1, 0] = MU * g
    # ln J = ln(1) up to the round-off of det F
    assert np.abs(tau - ref).max() <= 1e-14 * MU


def test_rigid_rotation_gives_zero_stress():
    rng = np.random.default_rng(0)
    R = []
    for _ in range(6):
        K = rng.standard_normal((3, 3))
        R.append(sl.expm(K - K.T))
    tau, _, _ = nh().update(np.array(R), {}, 0.0)
    assert np.abs(tau).max() <= 1e-14 * MU


def test_small_strain_matches_linear_elastic_tangent():
    rng = np.random.default_rng(1)
    G = rng.standard_normal((5, 3, 3))
    for eps_size in (1e-3, 1e-4):
        F = np.eye(3) + eps_size * G
        tau, _, _ = nh().update(F, {}, 0.0)
        eps = 0.5 * (F + F.transpose(0, 2, 1)) - np.eye(3)
        voigt = np.stack([eps[:, 0, 0], eps[:, 1, 1], eps[:, 2, 2], 2 * eps[:, 1, 2], 2 * eps[:, 0, 2],
                          2 * eps[:, 0, 1]], axis=1)
        lin = voigt @ spg.LinearElastic(E, NU).elasticity(3).T
        got = np.stack([tau[:, 0, 0], tau[:, 1, 1], tau[:, 2, 2], tau[:, 1, 2], tau[:, 0, 2], tau[:, 0, 1]], axis=1)
        # O(|eps|^2) with a constant of a few moduli
        assert np.abs(got - lin).max() <= 20.0 * E * eps_size ** 2
        # and Hencky (LinearElastic.update) agrees to the same order
        tau_h, _, _ = spg.LinearElastic(E, NU).update(F, {}, 0.0)
        assert np.abs(tau - tau_h).max() <= 20.0 * E * eps_size ** 2
    assert np.array_equal(nh().elasticity(3), spg.LinearElastic(E, NU).elasticity(3))
    assert np.array_equal(nh().elasticity(2), spg.LinearElastic(E, NU, plane="strain").elasticity(2))


def test_protocol_defaults_of_the_base_class():
    m = nh()
    assert m.initial_state(4) == {}
    assert m.flow_data({}, {}, 4) is None and m.fields({}) == {} and m.scene_requirements() == ()
    with pytest.raises(InputError, match="cannot supply the effect"):
        m.check_effects({"plasticity"})
    with pytest.raises(InputError, match="dimension must be 2 or 3"):
        m.check_dim(1)
    twin = m.elastic(2)
    assert isinstance(twin, spg.LinearElastic) and twin.plane == "strain"
    assert np.allclose(twin.elastic_moduli(), (LAM, MU), rtol=1e-14, atol=0)


# -- statics -----------------------------------------------------------------------------------

def _grid(n=6, jitter=0.0):
    return spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (n, n), jitter=jitter, seed=3)


def test_statics_stiffness_is_linear_elastic_and_patch_test_passes():
    cloud = _grid()
    K_nh = spg.LinearModel(cloud, nh()).stiffness()
    K_le = spg.LinearModel(cloud, spg.LinearElastic(E, NU, plane="strain")).stiffness()
    assert (K_nh != K_le).nnz == 0

    rng = np.random.default_rng(7)
    B = rng.standard_normal((2, 2)) * 1e-3
    u = lambda X: X @ B.T
    mask = np.zeros(cloud.n, dtype=bool)
    mask[cloud.boundary_particles] = True
    sol = spg.LinearModel(cloud, nh()).solve(dirichlet=[spg.Dirichlet(lambda X: mask, u)])
    scale = np.abs(u(cloud.X)).max()
    assert np.abs(sol.coefficients - u(cloud.X)).max() <= 1e-10 * scale
    # the stress of the solution is the material's tangent times the constant strain
    eps = 0.5 * (B + B.T)
    C = nh().elasticity(2)
    s = C @ np.array([eps[0, 0], eps[1, 1], 2 * eps[0, 1]])
    got = sol.stress(np.array([[0.5, 0.5]]))[0]
    assert np.allclose(got, [[s[0], s[2]], [s[2], s[1]]], rtol=1e-8, atol=1e-8 * np.abs(s).max())


def test_statics_refuses_an_object_without_elasticity():
    class NoTangent:
        pass

    with pytest.raises(spg.InputTypeError, match=r"material must be a LinearElastic.*elasticity\(dim\)"):
        spg.LinearModel(_grid(3), NoTangent())


# -- explicit dynamics ------------------------------------------------------------------------

def _run(material, steps=60):
    cloud = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 0.5), (8, 5), jitter=0.2, seed=3, cell="quad")
    body = Body(cloud, material, RHO, spg.Options(integration="scni"))
    X = cloud.X
    v0 = 0.5 * np.sin(np.pi * X) + 0.2 * (X - X.mean(0))[:, ::-1] * [-1.0, 1.0]
    job = Job(body, v0, end_time=1.0, output_every=1e30)
    job.start()
    job.end_time = steps * job.dt * (1 - 1e-9)
    res = job.run(progress=False)
    return job, res


def test_explicit_body_runs_the_plugin_like_hencky_at_small_strain():
    job_nh, res_nh = _run(nh())
    job_le, res_le = _run(spg.LinearElastic(E, NU, plane="strain"))
    # the stable step comes from the elastic twin of elastic_moduli(): the same to round-off
    assert job_nh.dt == pytest.approx(job_le.dt, rel=1e-12)
    assert res_nh.steps == res_le.steps > 0
    u_nh, u_le = res_nh.final.u, res_le.final.u
    assert np.abs(u_nh).max() > 0
    # strains ~ v / c ~ 1e-4: the two hyperelastic laws agree to O(strain) relative
    assert np.abs(u_nh - u_le).max() <= 1e-3 * np.abs(u_le).max()
    # no history, no plastic output fields
    assert job_nh.body.state == {}
    assert not hasattr(res_nh.final, "plastic_strain")


# -- a scene from a TOML table -------------------------------------------------------------------

def test_scene_keys_and_from_scene_of_the_plugin():
    tab = {"model": NAME, "density": RHO, "mu": MU, "lam": LAM}
    params = schema.read(tab, MATERIALS.get(NAME).SCENE_KEYS, "material", extra=("model", "density"))
    m = MATERIALS.get(NAME).from_scene(params, 2, RHO)
    assert isinstance(m, NeoHookean) and (m.mu, m.lam) == (MU, LAM)
    with pytest.raises(InputError, match=r"material.mu = 0.0 is not allowed: expected a number > 0.0"):
        schema.read(dict(tab, mu=0.0), NeoHookean.SCENE_KEYS, "material", extra=("model", "density"))


SCENE_TOML = f"""
[scene]
name = "plugin"
dim = 2
end_time = 3e-4
effects = []

[geometry]
shape = "box"
lower = [0.0, 0.0]
upper = [0.1, 0.02]
spacing = 0.01

[material]
model = "{NAME}"
density = 1000.0
mu = {spg.LinearElastic(1e8, 0.3).lame[1]!r}
lam = {spg.LinearElastic(1e8, 0.3).lame[0]!r}

[[boundary]]
type = "velocity"
where = {{ axis = "x", value = 0.0 }}
velocity = [0.1, 0.0]
components = ["x"]
"""


def test_scene_from_toml_runs_the_plugin(tmp_path):
    path = tmp_path / "plugin.toml"
    path.write_text(SCENE_TOML)
    scene = spg.Scene.from_toml(str(path))
    assert isinstance(scene.material, NeoHookean)
    res = scene.run(progress=False)
    f = res.final
    assert res.steps > 0 and np.all(np.isfinite(f.u)) and np.abs(f.u).max() > 0
    # the same scene with the elastic model of the same Lame parameters (Hencky): strains
    # ~ v / c ~ 3e-4, so the displacements agree to O(strain) relative
    head, tail = SCENE_TOML.split("mu = ")
    elastic = (head.replace(f'model = "{NAME}"', 'model = "elastic"') + "E = 1e8\nnu = 0.3\n\n[[boundary]]"
               + tail.split("[[boundary]]")[1])
    path2 = tmp_path / "elastic.toml"
    path2.write_text(elastic)
    ref = spg.Scene.from_toml(str(path2)).run(progress=False).final
    assert np.abs(f.u - ref.u).max() <= 1e-2 * np.abs(ref.u).max()


# -- the built-ins speak the same protocol ----------------------------------------------------------

def test_builtin_scene_keys_from_scene_and_requirements():
    J2, JC, LE = spg.J2Plasticity, spg.JohnsonCook, spg.LinearElastic
    assert [MATERIALS.get(k) for k in ("elastic", "j2", "johnson_cook")] == [LE, J2, JC]
    read = lambda tab, cls: schema.read(tab, cls.SCENE_KEYS, "material", extra=("model", "density"))
    for bad, words in (({"E": 0.0, "nu": 0.3}, "material.E = 0.0 is not allowed: expected a number >= 1e-06"),
                       ({"E": 1.0, "nu": 0.5}, "material.nu = 0.5 is not allowed: expected a number < 0.5"),
                       ({"E": 1.0, "nu": -1.0}, "material.nu = -1.0 is not allowed: expected a number > -1.0")):
        with pytest.raises(InputError, match=words.replace(".", r"\.")):
            read(bad, LE)
    with pytest.raises(InputError, match="missing"):
        read({"E": 1.0, "nu": 0.3, "A": 1.0}, JC)

    assert LE.from_scene(read({"E": E, "nu": NU}, LE), 2, RHO) == LE(E, NU, plane="strain")
    assert LE.from_scene(read({"E": E, "nu": NU}, LE), 3, RHO) == LE(E, NU)
    j2 = J2.from_scene(read({"E": E, "nu": NU, "yield_stress": 4e8, "hardening": 1e8}, J2), 3, RHO)
    assert j2 == J2(E, NU, 4e8, 1e8, density=RHO)
    jc_tab = {"E": E, "nu": NU, "A": 3e8, "B": 5e8, "n": 0.3, "C": 0.02, "heat_capacity": 450.0}
    jc = JC.from_scene(read(jc_tab, JC), 3, RHO)
    assert jc == JC(E, NU, 3e8, 5e8, 0.3, C=0.02, heat_capacity=450.0, density=RHO)

    msg = lambda req: [f"{reason} but scene.effects does not name '{effect}'{hint}" for effect, reason, hint in req]
    assert LE(E, NU).scene_requirements() == ()
    assert msg(j2.scene_requirements()) == ["material.model = 'j2' is plastic but scene.effects does not name "
                                            "'plasticity'"]
    assert msg(jc.scene_requirements()) == [
        "material.model = 'johnson_cook' is plastic but scene.effects does not name 'plasticity'",
        "material.C = 0.02 is a Johnson-Cook rate term but scene.effects does not name 'rate_dependence' "
        "(set C = 0 or add the effect)"]
    assert [r[0] for r in JC(E, NU, 3e8, 5e8, 0.3).scene_requirements()] == ["plasticity"]


def test_builtin_flow_data_fields_and_elastic_twin():
    PL = frozenset({"plasticity"})
    j2 = spg.J2Plasticity(E, NU, 4e8, 1e9)
    old = j2.initial_state(3, PL)
    F = np.tile(np.eye(3), (3, 1, 1))
    F[1, 0, 1] = F[2, 0, 1] = 0.02  # points 1 and 2 yield, point 0 does not
    _, new, _ = j2.update(F, old, 0.0, PL)
    flowing, H = j2.flow_data(old, new, 2)
    assert flowing.tolist() == [False, True] and H.shape == (2,)
    assert np.allclose(H, 1e9, rtol=1e-6)
    assert j2.flow_data({}, {}, 3) is None  # no plasticity effect: no flow
    assert set(j2.fields(new)) == {"plastic_strain"} and j2.fields(new)["plastic_strain"] is new["plastic_strain"]
    assert spg.J2Plasticity.FIELDS == ("plastic_strain",) and spg.LinearElastic.FIELDS == ()
    assert set(spg.JohnsonCook.FIELDS) == {"plastic_strain", "temperature"}
    assert spg.LinearElastic(E, NU).fields({}) == {} and spg.LinearElastic(E, NU).flow_data({}, {}, 0) is None
    for dim, plane in ((2, "strain"), (3, None)):
        assert j2.elastic(dim) == spg.LinearElastic(E, NU, plane=plane)
