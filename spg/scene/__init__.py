"""Scenes: TOML (or dict) descriptions of explicit runs, validated by the owners of each
section, built into a :class:`spg.explicit.job.Job`; the ``spg`` command line.
"""
from .scene import EFFECTS, BodyForce, Scene, build_cloud, disk, extrude, quarter_disk

__all__ = ["EFFECTS", "BodyForce", "Scene", "build_cloud", "disk", "extrude", "quarter_disk"]
