"""Edge-on impact (Kalthoff-Winkler), 2D plane strain: the angle of the crack that leaves the notch.

**Specimen (half model by symmetry).** The full specimen is 100 mm along the impact (x) by
200 mm across it (y), with two 50 mm notches parallel to x from the impacted edge x = 0 at
y = +-25 mm; a projectile strikes the edge between them. The half model is the square
0 <= x, y <= 100 mm with the symmetry line y = 0 (zero y-velocity there) and one notch along
x = 0 .. 50 mm above the line y = 25 mm. The notch is a slit of removed cells one particle spacing
h wide (its lower face on y = 25 mm, its upper face on y = 25 mm + h, its tip a flat end at
x = 50 mm), much wider than the experiment's 0.3 mm at these spacings; the particles of its two
faces stay, and the visibility criterion (``Options.visibility``, spg.approximation.visibility)
keeps every support from reaching across it (checked in every case: ``pairs_across``, the point
-particle pairs that join the two faces, is 0). The mesh is a uniform quad grid of spacing h built
here (``notched_plate``, spg.ParticleCloud.from_arrays).

**Material.** Maraging steel, linear elastic, E 191 GPa, nu 0.3, density 8000 kg/m^3 (plane-strain
P-wave speed 5.67 km/s, shear wave 3.03 km/s), brittle: the failure effect with the
``principal_stress`` criterion (a bond breaks when the mean largest principal stress of its two
particles reaches sigma_c), calibrated from the fracture energy G_c = 22 kJ/m^2 through the
plane-strain Irwin relation K_Ic = sqrt(E' G_c), E' = E / (1 - nu^2) (K_Ic = 68 MPa m^1/2), in two
ways, each tied to the spacing h because a particle's stress is a mean over its nodal domain:

* ``tip_stress``: the LEFM near-tip field sigma = K / sqrt(2 pi r) evaluated at r = h / 2, the
  distance from the tip of the centre of a tip particle's domain (the point method of the theory of
  critical distances, with the resolution as the distance): sigma_c = K_Ic / sqrt(pi h);
* ``crack_band``: the elastic energy of a band one particle row wide at the strength, released when
  its bonds break, equals G_c per unit crack area (Bazant & Oh 1983, Mater. Struct. 16:155, for a
  sudden drop): sigma_c^2 h / (2 E') = G_c, sigma_c = sqrt(2 E' G_c / h) = sqrt(2 pi) times the
  tip_stress value.

**Load.** The projectile (the same steel, 32 m/s) is not modelled: an elastic impact of equal
impedances gives the struck face the particle velocity V / 2 while they touch, so the particles of
the edge x = 0, 0 <= y <= 25 mm have their x-velocity prescribed at 16 m/s from t = 0 (their
y-velocity free), as in the standard numerical treatment (Belytschko, Chen, Xu, Zi 2003, IJNME
58:1873; Borden et al. 2012, CMAME 217:77, with 16.5 m/s for a 33 m/s projectile). The default GMF
approximation with the multiple-stress-point rule (``integration = "spg"``, which the failure
effect needs) and reference resets on the default trigger; end time 90 us.

**Measurements.** The crack bonds are the pairs a criterion broke (not those refused later because
they cross the crack), each at its midpoint in the initial configuration and with the time it
broke. The notch tip is the centre of the flat end, (50 mm, 25 mm + h / 2). Initiation: the first
crack bond whose midpoint lies within 2 h of the tip. The crack from the notch: the bonds that join it, in time
order, each within 1.5 h of a bond already in it when it breaks (damage elsewhere, bridged to it
later, is left out); its running tip: those of them that set a new largest distance from the
notch tip. Its angle: the total least-squares line through the running-tip midpoints at 10 to
30 mm from the notch tip, oriented away from the tip (the local direction of the path there), measured from the notch direction +x towards +y (experiments: about 70 degrees, Kalthoff
& Winkler 1988; Kalthoff 2000, Int. J. Fract. 101:1). ``chord_deg``: the direction from the notch tip to the running tip where it first
gets 30 mm from it (the mean direction of the first 30 mm). ``length_mm``: the largest distance of a bond of
that crack from the tip; ``reach_30mm_us``: when the running tip first got 30 mm from it.

Run: ``python -m verification --study kalthoff [--quick]`` (writes ``reports/kalthoff/``; the quick
level 2.5 mm only, to ``reports/quick/kalthoff/``). Single case: ``python -m verification.kalthoff
--h 2.5 --calibration tip_stress``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from .common import begin_study, cached, markdown_table, new_figure, save_figure, write_csv, write_markdown

STUDY = "kalthoff"
SIZE = 0.1  # half-model edge (m)
NOTCH_Y = 0.025  # lower face of the notch (m): the distance of the notch from the symmetry line
NOTCH_LENGTH = 0.05  # (m)
E, NU, RHO = 191e9, 0.3, 8000.0
G_C = 22e3  # fracture energy (J/m^2)
PROJECTILE = 32.0  # m/s
V_FACE = PROJECTILE / 2.0  # the prescribed velocity of the struck face (equal impedances)
END = 90e-6  # s
CALIBRATIONS = ("tip_stress", "crack_band")
#: spacings (mm) of the full and the quick run
LEVELS = {"full": (2.5, 5.0 / 3.0, 1.25), "quick": (2.5,)}
#: the annulus around the notch tip (m) in which the crack's angle is fitted
FIT = (0.010, 0.030)


def critical_stress(h: float, calibration: str) -> float:
    """sigma_c (Pa) of the ``principal_stress`` criterion at spacing ``h`` (m) (module docstring)."""
    k_ic = np.sqrt(E / (1.0 - NU ** 2) * G_C)
    if calibration == "tip_stress":
        return float(k_ic / np.sqrt(np.pi * h))
    if calibration == "crack_band":
        return float(np.sqrt(2.0 * E / (1.0 - NU ** 2) * G_C / h))
    raise ValueError(f"calibration {calibration!r}: expected one of {CALIBRATIONS}")


def notched_plate(h: float):
    """Nodes (N, 2) and quads (E, 4) of the half model at spacing ``h`` (m): the uniform grid less
    the cells of the notch (the row between y = NOTCH_Y and NOTCH_Y + h, x < NOTCH_LENGTH)."""
    n = int(round(SIZE / h))
    j0, ia = int(round(NOTCH_Y / h)), int(round(NOTCH_LENGTH / h))
    for v, k, name in ((SIZE, n, "the plate"), (NOTCH_Y, j0, "the notch position"),
                       (NOTCH_LENGTH, ia, "the notch length")):
        if abs(k * h - v) > 1e-9 * SIZE:
            raise ValueError(f"spacing {h} m does not divide {name} ({v} m)")
    x = np.linspace(0.0, SIZE, n + 1)
    X = np.column_stack([np.tile(x, n + 1), np.repeat(x, n + 1)])

    def idx(i, j):
        return j * (n + 1) + i

    cells = [(idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1))
             for j in range(n) for i in range(n) if not (j == j0 and i < ia)]
    return X, np.array(cells, dtype=np.int64)


def notch_tip(h: float) -> np.ndarray:
    return np.array([NOTCH_LENGTH, NOTCH_Y + 0.5 * h])


def _pairs_across(body, X, h) -> int:
    """(point, particle) pairs of the body's integration points that join the notch's faces."""
    p = body.points
    rows = np.repeat(np.arange(p.n_points), np.diff(p.indptr))
    own, nb = p.parent[rows], p.indices
    tol = 1e-6 * h
    lower = (np.abs(X[:, 1] - NOTCH_Y) < tol) & (X[:, 0] < NOTCH_LENGTH - tol)
    upper = (np.abs(X[:, 1] - NOTCH_Y - h) < tol) & (X[:, 0] < NOTCH_LENGTH - tol)
    return int(np.sum((lower[own] & upper[nb]) | (upper[own] & lower[nb])))


def simulate(h_mm: float, calibration: str, end: float = END) -> dict:
    """One run at spacing ``h_mm`` (mm); returns the measurements and the crack (module docstring)."""
    import spg
    from spg.explicit.body import Body
    from spg.explicit.conditions import Prescribed
    from spg.explicit.failure import Failure
    from spg.explicit.integrator import ResetTrigger
    from spg.explicit.job import Job, RunError

    h = h_mm * 1e-3
    X, cells = notched_plate(h)
    cloud = spg.ParticleCloud.from_arrays(X, cells, "quad")
    X = cloud.X
    sigma_c = critical_stress(h, calibration)
    eff = Failure({"criterion": ["principal_stress"], "principal_stress": sigma_c}, 2)
    body = Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO,
                spg.Options(integration="spg", approximation="gmf", visibility=True), hooks=[eff])
    across = _pairs_across(body, X, h)
    tol = 1e-6 * h
    struck = np.flatnonzero((X[:, 0] < tol) & (X[:, 1] <= NOTCH_Y + tol))
    sym = np.flatnonzero(X[:, 1] < tol)
    conds = [Prescribed(struck, [0], [V_FACE, 0.0], label="impact"),
             Prescribed(sym, [1], [0.0, 0.0], label="symmetry", position=[0.0])]
    when: dict[int, float] = {}
    track = {"first_failed_reset": None}

    def cb(j):
        if eff.crack.size > len(when):
            seen = np.fromiter(when.keys(), np.int64, len(when))
            for k in np.setdiff1d(eff.crack, seen):
                when[int(k)] = j.integ.time
        if track["first_failed_reset"] is None and eff.counts["failed_resets"]:
            track["first_failed_reset"] = j.integ.time

    job = Job(body, np.zeros_like(X), end_time=end, conditions=conds, reset=ResetTrigger(), effects=[eff],
              callback=cb, name=f"kalthoff-{h_mm:g}-{calibration}", threads=1)
    t0 = time.perf_counter()
    status = "completed"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # failed resets and energy warnings: counted below
        try:
            job.run(progress=False)
        except RunError as exc:
            status = f"stopped: {str(exc)[:160]}"
    wall = time.perf_counter() - t0
    N = cloud.n
    keys = np.array(sorted(when, key=lambda k: (when[k], k)), dtype=np.int64)
    t = np.array([when[int(k)] for k in keys])
    mid = 0.5 * (X[keys // N] + X[keys % N]) if keys.size else np.zeros((0, 2))
    f = job.fields()
    out = dict(particles=int(N), sigma_c_MPa=sigma_c / 1e6, pairs_across=across, status=status,
               completed=status == "completed", time_us=job.integ.time * 1e6, steps=int(job.integ.step),
               resets=int(job.resets), failed_resets=int(eff.counts["failed_resets"]),
               first_failed_reset_us=None if track["first_failed_reset"] is None
               else track["first_failed_reset"] * 1e6,
               crack_bonds=int(keys.size), refused=int(eff.counts["refused"]), free=int(eff.counts["free"]),
               energy_error=float(job.monitor.error()), wall_s=wall,
               mid=mid, t_break=t, X=X, damage=np.asarray(f["damage"], float))
    return out


def crack_from_notch(mid: np.ndarray, t: np.ndarray, h: float):
    """The crack grown from the notch, in the order its bonds broke: the first crack bond within 2 h
    of the notch tip, then every bond that, when it breaks, lies within 1.5 h of a bond already in
    it (damage elsewhere that a later bond bridges to it is not taken in). Returns the indices
    into ``mid`` (time order) and the running tip: those of them that set a new largest distance
    from the notch tip. Both empty when no crack bond lies near the tip."""
    tip = notch_tip(h)
    order = np.argsort(t, kind="stable")
    r = np.linalg.norm(mid - tip, axis=1) if len(mid) else np.zeros(0)
    crack, front, far = [], [], -1.0
    for k in order:
        if not crack:
            if r[k] > 2.0 * h:
                continue
        elif np.min(np.linalg.norm(mid[crack] - mid[k], axis=1)) > 1.5 * h * (1 + 1e-9):
            continue
        crack.append(int(k))
        if r[k] > far:
            far = r[k]
            front.append(int(k))
    return np.array(crack, dtype=np.int64), np.array(front, dtype=np.int64)


def crack_angle(points: np.ndarray, tip: np.ndarray) -> float:
    """Angle (degrees, from +x towards +y) of the total least-squares line through ``points``,
    oriented away from ``tip``; NaN for fewer than 3 points."""
    if len(points) < 3:
        return float("nan")
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    d = vt[0]
    if np.dot(c - tip, d) < 0:
        d = -d
    return float(np.degrees(np.arctan2(d[1], d[0])))


def measure(mid, t, h: float) -> dict:
    mid, t = np.asarray(mid, float).reshape(-1, 2), np.asarray(t, float)
    tip = notch_tip(h)
    crack, front = crack_from_notch(mid, t, h)
    if not crack.size:
        return dict(initiation_us=None, length_mm=0.0, fit_points=0, angle_deg=float("nan"),
                    chord_deg=float("nan"), crack=[], front=[], reach_30mm_us=None)
    r = np.linalg.norm(mid[front] - tip, axis=1)
    fit = front[(r >= FIT[0]) & (r <= FIT[1])]
    beyond = front[r >= FIT[1]]
    return dict(initiation_us=float(t[crack[0]] * 1e6), length_mm=float(r.max() * 1e3), fit_points=int(fit.size),
                angle_deg=crack_angle(mid[fit], tip), crack=crack, front=front,
                chord_deg=float(np.degrees(np.arctan2(*(mid[beyond[0]] - tip)[::-1]))) if beyond.size else float("nan"),
                reach_30mm_us=float(t[beyond[0]] * 1e6) if beyond.size else None)


def table(quick: bool, progress=print) -> list[dict]:
    rows = []
    for h in LEVELS["quick" if quick else "full"]:
        for cal in CALIBRATIONS:
            progress(f"kalthoff: h = {h:.3g} mm, {cal}")
            r = cached(STUDY, dict(h_mm=h, calibration=cal, end_us=END * 1e6), lambda: simulate(h, cal),
                       sources=("spg",))
            rows.append({**r, **measure(r["mid"], r["t_break"], h * 1e-3)})
    return rows


def _plot(rows, quick):
    figs = []
    for r in rows:
        h = r["h_mm"] * 1e-3
        fig, (ax,) = new_figure(1, 5.2, 4.6)
        X = np.asarray(r["X"]) * 1e3
        dmg = np.asarray(r["damage"])
        sc = ax.scatter(X[:, 0], X[:, 1], c=dmg, s=4 if r["h_mm"] < 2 else 8, cmap="viridis", vmin=0, vmax=1)
        fig.colorbar(sc, ax=ax, label="damage (end)")
        mid = np.asarray(r["mid"]).reshape(-1, 2) * 1e3
        crack = np.asarray(r["crack"], dtype=int)
        if len(mid):
            ax.plot(mid[:, 0], mid[:, 1], ".", color="C3", ms=2.5, label="crack bonds (midpoints)")
        if crack.size:
            ax.plot(mid[crack, 0], mid[crack, 1], ".", color="k", ms=3, label="crack from the notch")
            fr = np.asarray(r["front"], dtype=int)
            ax.plot(mid[fr, 0], mid[fr, 1], "o", mfc="none", color="C1", ms=4, label="its running tip")
        tip = notch_tip(h) * 1e3
        ax.plot([0, NOTCH_LENGTH * 1e3], [NOTCH_Y * 1e3 + 0.5 * r["h_mm"]] * 2, "w-", lw=2)
        for a, style in ((r["angle_deg"], "C1--"), (70.0, "C0:")):
            if a is not None and np.isfinite(a):
                ax.plot([tip[0], tip[0] + 60 * np.cos(np.radians(a))], [tip[1], tip[1] + 60 * np.sin(np.radians(a))],
                        style, lw=1.2, label=f"{a:.1f} deg" + (" (experiment)" if a == 70.0 else " (fit)"))
        for rad in FIT:
            th = np.linspace(0, np.pi, 60)
            ax.plot(tip[0] + rad * 1e3 * np.cos(th), tip[1] + rad * 1e3 * np.sin(th), color="0.6", lw=0.6)
        ax.set_xlim(0, 100)
        ax.set_ylim(0, 100)
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(f"h = {r['h_mm']:.3g} mm, {r['calibration']}, t = {r['time_us']:.1f} us", fontsize=9)
        ax.legend(fontsize=6, loc="upper left")
        figs.append(save_figure(fig, STUDY, f"kalthoff_{r['calibration']}_h{r['h_mm']:.3g}".replace(".", "p") + ".png"))
    return figs


def _summary(r: dict) -> str:
    """One line per case, from its measured numbers."""
    head = f"* h = {r['h_mm']:.3g} mm, {r['calibration']} (sigma_c {r['sigma_c_MPa']:.0f} MPa): "
    if r["initiation_us"] is None:
        return head + "no bond broke near the notch tip."
    s = head + f"the crack initiates at {r['initiation_us']:.1f} us; "
    if r["fit_points"] >= 3:
        reach = ("never 30 mm from the notch tip" if r["reach_30mm_us"] is None
                 else f"30 mm from the notch tip at {r['reach_30mm_us']:.1f} us")
        s += (f"it runs {r['length_mm']:.0f} mm, its running tip {reach}; angle {r['angle_deg']:.1f} deg "
              f"(fit at 10-30 mm), chord "
              f"{r['chord_deg']:.1f} deg, against about 70 in the experiments")
    else:
        s += f"it arrests after {r['length_mm']:.1f} mm (no angle)"
    if r["first_failed_reset_us"] is not None:
        s += f"; first failed reset at {r['first_failed_reset_us']:.1f} us"
    return s + ("." if r["completed"] else f"; the run stopped at {r['time_us']:.1f} us (energy balance).")


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS["quick" if quick else "full"]
    begin_study(STUDY, quick, "h = " + ", ".join(f"{h:.3g}" for h in levels) + " mm; calibrations "
                + ", ".join(CALIBRATIONS) + f"; end {END * 1e6:g} us")
    rows = table(quick, progress)
    cols = ["h_mm", "calibration", "particles", "sigma_c_MPa", "pairs_across", "initiation_us", "angle_deg",
            "chord_deg", "fit_points", "length_mm", "reach_30mm_us", "crack_bonds", "free", "status", "time_us", "steps", "resets",
            "failed_resets", "first_failed_reset_us", "energy_error", "wall_s"]
    df = pd.DataFrame([{c: r[c] for c in cols} for r in rows])
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    figs = _plot(rows, quick)
    show = df.copy()
    show["status"] = show["status"].str.slice(0, 90)
    body = [
        __doc__.split("Run:")[0].strip(),
        "Run: `python -m verification --study kalthoff` (levels h = " + ", ".join(f"{h:.3g}" for h in levels)
        + " mm, both calibrations; one thread per run). `angle_deg`: NaN when the crack from the notch has fewer "
        "than 3 bonds in the 10-30 mm annulus (it did not run that far). `first_failed_reset_us`: the first "
        "reference reset after bond failure that could not be made (the job rebuilds in the old reference).",
        "## Results", markdown_table(show, index=False, floatfmt=".4g"),
        "## Per level",
        "\n".join(_summary(r) for r in rows),
        "## Limitation: failed resets after the crack has opened",
        "Once the crack has opened and particles near it are free mass points, the reference reset that "
        "every bond failure asks for can fail: the reset builds the new reference from the current positions "
        "of the mesh nodes, and the quad cells across the opened crack or around a free particle are then "
        "inverted or degenerate (the job's message: `inverted or degenerate quad cell ... the Jacobian "
        "determinant vanishes or changes sign inside the cell`). The failure effect then rebuilds the shape "
        "functions in the old reference, which moves positions by the change of the approximation; the energy "
        "balance error grows from there and the run stops when it passes 5 % (`status`, `time_us`). The "
        "angle and initiation are measured on bonds that broke before the first failed reset wherever "
        "`reach_30mm_us` < `first_failed_reset_us`; the damage after it (in the pictures) is not to be read "
        "as physics. Reproduce: `python -m verification.kalthoff --h 2.5 --calibration tip_stress`.",
        "## Crack bonds and damage at the end",
        "Damage: the fraction of a particle's first bonds that are broken. Red: every crack bond (midpoint, "
        "initial configuration); black: the crack from the notch; grey arcs: the fit annulus; the white bar: "
        "the notch.",
        "\n".join(f"![{f}]({f})" for f in figs),
    ]
    write_markdown(STUDY, "Edge-on impact (Kalthoff-Winkler), plane strain: crack angle", body)
    return df


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m verification.kalthoff")
    p.add_argument("--h", type=float, default=2.5, help="spacing (mm)")
    p.add_argument("--calibration", choices=CALIBRATIONS, default="tip_stress")
    p.add_argument("--end", type=float, default=END * 1e6, help="end time (us)")
    a = p.parse_args(argv)
    r = simulate(a.h, a.calibration, a.end * 1e-6)
    r.update(measure(r["mid"], r["t_break"], a.h * 1e-3))
    for k in ("particles", "sigma_c_MPa", "pairs_across", "status", "time_us", "steps", "resets", "failed_resets",
              "first_failed_reset_us", "crack_bonds", "initiation_us", "angle_deg", "fit_points", "length_mm",
              "reach_30mm_us",
              "energy_error", "wall_s"):
        print(f"{k}: {r[k]}")


if __name__ == "__main__":
    main()
