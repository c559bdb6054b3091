"""Materials behind one protocol (statics: a small-strain tangent; explicit: a finite-strain
update), registered by scene name. Return-map kernels live in :mod:`spg.materials.kernels`.
"""
from .models import *  # noqa: F401,F403
from .models import __all__
