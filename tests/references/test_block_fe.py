"""The plane-strain block reference (references/block_fe.py): facts of the elastic start."""
import numpy as np
import pytest

from references.block_fe import BLOCK_STEEL, BlockRun, block_model


def test_block_model_is_one_layer_held_out_of_plane():
    m, top, bottom = block_model(4)
    assert m.elements == 16 and m.nodes == 50
    assert m.fixed[:, 2].all()
    assert m.fixed[bottom, :2].all() and not m.fixed[top, :2].any()
    # masses per metre of thickness: density times the block's area
    assert m.mass.sum() == pytest.approx(BLOCK_STEEL.rho * 0.01 ** 2, rel=1e-12)


def test_elastic_compression_force_lies_between_the_plane_strain_bounds():
    """A slow elastic compression (0.1 % reduction, below the 0.18 % yield strain, over 10 wave
    transits): the platen force per metre lies between the frictionless plane-strain value
    E / (1 - nu^2) eps S and the laterally constrained one (lam + 2 mu) eps S, because sticking
    platens restrain the lateral expansion partly (the free sides let it bulge)."""
    E, nu, S = BLOCK_STEEL.E, BLOCK_STEEL.nu, 0.01
    run = BlockRun("compression", 6, 0.5, target=1e-3, record_every=1)
    run.advance()
    assert run.status == "completed"
    r, F = run.hist["reached"], run.hist["F"]
    r, F = np.asarray(r), np.asarray(F)
    late = r > 0.8e-3
    k = F[late] / r[late]  # force per unit reduction (N/m), the oscillation averaged out below
    lo = E / (1 - nu ** 2) * S
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    hi = (lam + 2 * mu) * S
    assert lo < k.mean() < hi
    assert run.forces.epo.max() == 0.0  # still elastic
    assert np.abs(run.x[:, 2] - run.model.X[:, 2]).max() == 0.0  # plane strain


@pytest.mark.long
def test_energy_error_of_the_start_is_first_order_in_the_step():
    """The largest energy-balance error of a shear run (n = 8, to gamma = 1) falls with the step,
    the start-up error of the return map's energy book: halving the step reduces it at least
    1.6-fold (first order is 2; measured to gamma = 5: 2.8 / 1.5 / 0.77 % at the step times
    1 / 0.5 / 0.25). On the coarser n = 4 the ratio was 1.57: not yet asymptotic there."""
    import references.block_fe as b

    errs = []
    for fac in (1.0, 0.5):
        run = BlockRun("shear", 8, 50.0, target=1.0)
        orig = b.stable_step

        def scaled(*a, _o=orig, _f=fac, **k):
            dt, lam, v = _o(*a, **k)
            return dt * _f, lam, v

        run.dt_meas *= fac
        run.dt_first *= fac
        b.stable_step = scaled
        try:
            run.advance()
        finally:
            b.stable_step = orig
        errs.append(run.result().max_energy_error)
    assert errs[0] / errs[1] > 1.6
