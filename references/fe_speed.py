"""Speed of the explicit FE reference against its yardstick (issue 17), measured side by side.

Independent of :mod:`spg`. In one process, on ~10 000-node meshes of the Taylor bar of case A
(J2, linear hardening; the quarter-bar O-grid of ``quarter_dims_for_nodes(10000)`` and the
axisymmetric ``nr x nz`` mesh of near-square elements with the closest node count):

* ``force``: one internal-force evaluation per call at a fixed deformed state in which every
  Gauss point yields (compression of 1 % with a smooth perturbation, reference history, the
  history not committed, so that every call does the same work), for

  - ``yardstick``: :class:`references.hex8_fast.Hex8J2FbarForce` (optimized J2 + F-bar hex8),
  - ``elastic hex8``: :class:`references.hex8_fast.Hex8Force` (elastic, no F-bar; context),
  - ``explicit_fe hex`` / ``explicit_fe axi``: :class:`references.explicit_fe.Forces` (the
    fused kernel of :mod:`references.fe_fast`, with the energy sums),
  - ``old explicit_fe hex`` / ``axi``: the force of ``references/explicit_fe.py`` at
    ``--old`` (default 7dd85d6, before issue 17), imported from that commit under another
    package name;

* ``step``: whole steps of the Taylor impact (:meth:`references.explicit_fe.Run.advance`:
  force, stable-step estimates every 100 steps, wall, kick and drift, energy records), from
  t = ``--t-start`` on, ``--steps`` steps; the same for the old code (its run continues from
  the same state, so it steps through the same states); the yardstick replays the positions
  of the same steps (force and history commit only, from the same plastic history).

Each measurement is repeated ``--repeats`` times, the methods alternating, and the best
repetition is kept (the machine is shared). Times per node and per call / step, in us.

Run (both thread counts need ``NUMBA_NUM_THREADS=2`` at start)::

    PYTHONPATH=. NUMBA_NUM_THREADS=2 python -m references.fe_speed --threads 1 2 \\
        --csv references/data/fe_speed.csv
"""
from __future__ import annotations

import argparse
import copy
import csv
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from . import explicit_fe as fe
from .hex8_fast import Hex8Force, Hex8J2FbarForce

ROOT = Path(__file__).resolve().parents[1]


def load_old(commit: str):
    """``references/explicit_fe.py`` (and the modules it imports) of ``commit`` as the package
    ``fe_old_<commit>``, from a temporary directory."""
    name = f"fe_old_{commit}"
    tmp = Path(tempfile.mkdtemp(prefix="fe_old_"))
    pkg = tmp / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for f in ("explicit_fe.py", "plasticity_nb.py"):
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:references/{f}"],
                             check=True, capture_output=True, text=True).stdout
        (pkg / f).write_text(src)
    sys.path.insert(0, str(tmp))
    return importlib.import_module(f"{name}.explicit_fe")


def axi_dims_for_nodes(n_nodes: int, R0=fe.CASE_A["R0"], L0=fe.CASE_A["L0"]):
    """``(nr, nz)`` with near-square elements (``nz = round(nr L0 / R0)``) and the node count
    ``(nr + 1)(nz + 1)`` closest to ``n_nodes``."""
    return min(((nr, int(round(nr * L0 / R0))) for nr in range(1, 200)),
               key=lambda d: abs((d[0] + 1) * (d[1] + 1) - n_nodes))


def plastic_state(model):
    """Positions at which every Gauss point of case A yields: 1 % compression along the axis
    with lateral expansion, plus a smooth perturbation of 2e-5 m."""
    X = model.X
    s = np.array([1.0, 1.0, -2.0]) if X.shape[1] == 3 else np.array([1.0, -2.0])
    return X * (1.0 + 0.01 * s) + 2e-5 * np.sin(X / 1e-3)


def _best(fn, calls, repeats):
    return min(_time(fn, calls) for _ in range(repeats))


def _time(fn, calls):
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def force_evaluators(hex_model, axi_model, old):
    """Name -> (callable doing one force evaluation, node count)."""
    xh, xa = plastic_state(hex_model), plastic_state(axi_model)
    out = {}
    y = Hex8J2FbarForce.from_model(hex_model)
    out["yardstick hex8 J2+F-bar"] = (lambda: y(xh), hex_model.nodes)
    el = Hex8Force.from_model(hex_model)
    out["elastic hex8 (no F-bar)"] = (lambda: el(xh), hex_model.nodes)
    for kind, m, x in (("hex", hex_model, xh), ("axi", axi_model, xa)):
        fo = fe.Forces(m)
        new = (fo.Fn, fo.ben, fo.epn, fo.Tn, fo.dwe, fo.psie)
        out[f"explicit_fe {kind}"] = (
            lambda fo=fo, x=x, new=new: fo._evaluate(x, 1e-8, False, new, fo.fe, fo.f), m.nodes)
        if old is not None:
            om = old.fe_model(m.kind, m.mesh, m.mesh.elem(), old.CASE_A["material"], m.R0, m.L0,
                              1.0 if m.axi else 4.0)
            ofo = old.Forces(om)
            # the former step() without committing the history: its kernel and scatter
            args = lambda ofo=ofo, om=om, x=x: (
                old._element_forces(x, om.conn, om.N, om.dNdX, om.w0, om.Rg, om.axi, ofo.fbar, False,
                                    ofo.Fo, ofo.beo, ofo.epo, *ofo.par, ofo.fe, ofo.Fn, ofo.ben,
                                    ofo.epn, ofo.dwe, ofo.psie),
                old._scatter(om.conn, ofo.fe, ofo.f))
            out[f"old explicit_fe {kind}"] = (args, m.nodes)
    return out


def taylor_states(hex_model, axi_model, t_start):
    """Runs of case A advanced (fast kernel) to ``t_start``: {"hex": Run, "axi": Run}."""
    runs = {}
    for kind, m in (("hex", hex_model), ("axi", axi_model)):
        run = fe.taylor_run(m, t_end=t_start)
        run.advance()
        run.t_end = None
        runs[kind] = run
    return runs


def _old_run(old, run):
    """A run of the old code in the state of ``run`` (same positions, velocities, history, step
    controls), so that it steps through the same states."""
    m = run.model
    om = old.fe_model(m.kind, m.mesh, m.mesh.elem(), old.CASE_A["material"], m.R0, m.L0,
                      1.0 if m.axi else 4.0)
    vel = np.zeros_like(m.X)
    orun = old.Run(om, vel, nsteps=1, wall=True)
    for k in ("x", "v", "t", "step", "dt", "dt_meas", "h_meas", "evec", "dt_prev", "U", "Wc", "T0"):
        setattr(orun, k, copy.deepcopy(getattr(run, k)))
    orun.f = run.f.copy()
    for k in ("Fo", "beo", "epo", "Wp"):
        setattr(orun.forces, k, copy.deepcopy(getattr(run.forces, k)))
    return orun


def step_measurements(runs, old, steps, repeats):
    """Per node-step seconds of whole Taylor steps: explicit_fe (and the old code) from the
    states ``runs``; the yardstick on the positions of the same steps."""
    best = {}
    for kind, run in runs.items():
        m = run.model
        # positions of the measured steps, and the yardstick's history at the start
        probe = copy.deepcopy(run)
        xs = []
        for _ in range(steps):
            probe.nsteps = probe.step + 1
            probe.advance()
            xs.append(probe.x.copy())
        for rep in range(repeats):
            r = copy.deepcopy(run)
            r.nsteps = r.step + steps
            t0 = time.perf_counter()
            r.advance()
            dt_new = (time.perf_counter() - t0) / steps
            assert np.array_equal(r.x, xs[-1])
            best[f"explicit_fe {kind}"] = min(best.get(f"explicit_fe {kind}", np.inf), dt_new / m.nodes)
            if old is not None:
                o = _old_run(old, run)
                o.nsteps = o.step + steps
                t0 = time.perf_counter()
                o.advance()
                dt_old = (time.perf_counter() - t0) / steps
                assert np.array_equal(o.x, xs[-1])   # the old code steps through the same states
                best[f"old explicit_fe {kind}"] = min(best.get(f"old explicit_fe {kind}", np.inf),
                                                      dt_old / m.nodes)
            if kind == "hex":
                y = Hex8J2FbarForce.from_model(m)
                Fo, be = run.forces.Fo, run.forces.beo
                Fi = np.linalg.inv(Fo)
                Cp = Fi @ be @ np.swapaxes(Fi, -1, -2)
                y.Cpo[...] = Cp[..., [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
                y.epo[...] = run.forces.epo
                t0 = time.perf_counter()
                for x in xs:
                    y(x)
                    y.commit()
                dt_y = (time.perf_counter() - t0) / steps
                best["yardstick hex8 J2+F-bar"] = min(best.get("yardstick hex8 J2+F-bar", np.inf),
                                                      dt_y / m.nodes)
        best[f"plastic fraction {kind}"] = float((run.forces.epo > 0).mean())
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description="explicit FE vs its yardstick: us per node and step")
    ap.add_argument("--nodes", type=int, default=10000)
    ap.add_argument("--threads", type=int, nargs="*", default=[1])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--calls", type=int, default=10, help="force calls per repetition")
    ap.add_argument("--steps", type=int, default=100, help="Taylor steps per repetition")
    ap.add_argument("--t-start", type=float, default=10e-6, help="start of the measured steps (s)")
    ap.add_argument("--old", default="7dd85d6", help="commit of the former explicit_fe ('' : none)")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    old = load_old(args.old) if args.old else None
    hex_model = fe.quarter_model(*fe.quarter_dims_for_nodes(args.nodes))
    axi_model = fe.axisymmetric_model(*axi_dims_for_nodes(args.nodes))
    print(f"hex {fe.quarter_dims_for_nodes(args.nodes)}: {hex_model.nodes} nodes, "
          f"{hex_model.elements} elements; axi {axi_dims_for_nodes(args.nodes)}: {axi_model.nodes} "
          f"nodes, {axi_model.elements} elements", flush=True)
    numba.set_num_threads(1)
    evals = force_evaluators(hex_model, axi_model, old)
    for fn, _ in evals.values():
        fn()                                   # compile
    runs = taylor_states(hex_model, axi_model, args.t_start)
    step_measurements({k: r for k, r in runs.items()}, old, 2, 1)   # compile the step kernels
    rows = []
    for nt in args.threads:
        numba.set_num_threads(nt)
        best = {k: np.inf for k in evals}
        for _ in range(args.repeats):
            for k, (fn, n) in evals.items():
                best[k] = min(best[k], _time(fn, args.calls) / n)
        steps = step_measurements(runs, old, args.steps, args.repeats)
        for k, v in best.items():
            rows.append(dict(threads=nt, measure="force", method=k, us_per_node=1e6 * v))
        for k, v in steps.items():
            if k.startswith("plastic"):
                continue
            rows.append(dict(threads=nt, measure="step", method=k, us_per_node=1e6 * v))
        ref_f = best["yardstick hex8 J2+F-bar"]
        ref_s = steps["yardstick hex8 J2+F-bar"]
        for r in rows:
            if r["threads"] == nt:
                r["ratio_to_yardstick"] = r["us_per_node"] / (1e6 * (ref_f if r["measure"] == "force" else ref_s))
        print(f"threads {nt} (plastic Gauss points in the Taylor window: hex "
              f"{steps['plastic fraction hex']:.2f}, axi {steps['plastic fraction axi']:.2f})")
        for r in rows:
            if r["threads"] == nt:
                print(f"  {r['measure']:5s} {r['method']:28s} {r['us_per_node']:8.3f} us/node  "
                      f"x{r['ratio_to_yardstick']:.2f}", flush=True)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            wr = csv.DictWriter(fh, ["threads", "measure", "method", "us_per_node", "ratio_to_yardstick"])
            wr.writeheader()
            for r in rows:
                wr.writerow({**r, "us_per_node": f"{r['us_per_node']:.3f}",
                             "ratio_to_yardstick": f"{r['ratio_to_yardstick']:.3f}"})


if __name__ == "__main__":
    main()
