"""Output of explicit runs: a ParaView time series of the particles and the energy history.

:class:`SeriesWriter` writes one VTU file per output step through meshio (the particles as
vertex cells at their current positions, with point data: displacement, velocity, stress
(Cauchy), J, and effective plastic strain / temperature when the run has them) and a ParaView
collection ``<name>.pvd`` listing the frames with their times, plus the history as
``history.csv`` (the columns of :data:`spg.explicit.job.HISTORY_COLUMNS`).

Layout of the point data: vectors have 3 components (x, y, z; z = 0 in 2D); the stress is the
full 3x3 Cauchy tensor as 9 components in row-major order (xx, xy, xz, yx, yy, yz, zx, zy, zz),
which ParaView shows as a tensor; in 2D (plane strain) zz is the out-of-plane stress and the
xz, yz components are zero. Scalars (J, plastic_strain, temperature) have one component.
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

#: Fields every run has, then those of the built-in materials (a material's :attr:`FIELDS` and an
#: effect's :attr:`FIELDS` add their own; see :func:`spg.scene.scene.output_fields`).
FIELDS = ("displacement", "velocity", "stress", "J", "plastic_strain", "temperature")


class SeriesWriter:
    """VTU frames + PVD collection + history CSV in ``directory``.

    Parameters
    ----------
    directory : output directory (created).
    name : file stem of the frames and the collection.
    X : (N, dim) original particle positions (the displacement field moves them).
    fields : field names to write (default all of :data:`FIELDS` that the run has, plus the
        fields of the run's effects: a :class:`spg.explicit.job.Job` adds their names with
        :meth:`add_fields`).
    """

    def __init__(self, directory: str, name: str, X: np.ndarray, fields=None):
        self.directory = directory
        self.name = name
        self.X = np.asarray(X, dtype=float)
        #: whether the field list is the default (the run's effects' fields are added to it)
        self.default_fields = fields is None
        self.fields = tuple(FIELDS if fields is None else fields)
        self.frames: list[tuple[float, str]] = []
        os.makedirs(directory, exist_ok=True)

    def add_fields(self, names) -> None:
        """Also write the fields ``names`` (those not listed yet, in order)."""
        self.fields = self.fields + tuple(n for n in dict.fromkeys(names) if n not in self.fields)

    def write(self, frame: int, t: float, data: dict) -> str:
        N, dim = self.X.shape
        x = self.X + data["displacement"]
        pts = np.zeros((N, 3))
        pts[:, :dim] = x
        point_data = {}
        for k in self.fields:
            if k not in data:
                continue
            a = np.asarray(data[k], dtype=float)
            if a.ndim == 2 and a.shape[1] == dim and dim == 2:
                a = np.column_stack([a, np.zeros(N)])
            elif a.ndim == 3:
                if a.shape[1:] == (2, 2):  # an in-plane tensor: embedded in 3x3
                    full = np.zeros((N, 3, 3))
                    full[:, :2, :2] = a
                    a = full
                a = a.reshape(N, -1)
            point_data[k] = a
        mesh = meshio.Mesh(pts, [("vertex", np.arange(N).reshape(-1, 1))], point_data=point_data)
        fname = f"{self.name}_{frame:05d}.vtu"
        mesh.write(os.path.join(self.directory, fname))
        self.frames = [f for f in self.frames if f[1] != fname] + [(float(t), fname)]
        self._write_pvd()
        return fname

    def _write_pvd(self):
        lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
        for t, f in self.frames:
            lines.append(f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(f)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        with open(os.path.join(self.directory, f"{self.name}.pvd"), "w") as fh:
            fh.write("\n".join(lines))

    def close(self, history) -> None:
        """Write the history CSV and, when matplotlib is installed, ``energy.png`` (the energies
        and the balance error over time)."""
        history.to_csv(os.path.join(self.directory, "history.csv"), index=False)
        try:
            import matplotlib
        except ImportError:  # optional: the CSV has the same numbers
            return
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.0, 4.0))
        t = history["time"].to_numpy(float)
        for key in ("kinetic", "internal", "plastic_work", "stabilization", "external_work", "contact_work"):
            if key in history and np.any(history[key].to_numpy(float) != 0.0):
                ax.plot(t, history[key], lw=1.0, label=key)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("energy (J)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        ax2 = ax.twinx()
        ax2.plot(t, 100.0 * history["energy_error"].to_numpy(float), "k:", lw=0.9)
        ax2.set_ylabel("energy balance error (%, dotted)")
        ax.set_title(self.name, fontsize=9)
        fig.tight_layout()
        fig.savefig(os.path.join(self.directory, "energy.png"), dpi=110)
        plt.close(fig)


__all__ = ["FIELDS", "SeriesWriter"]
