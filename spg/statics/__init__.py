"""Linear statics over the seam: assembly, boundary data, Nitsche terms, topology checks,
solvers, the solution, and the :class:`LinearModel` facade.
"""
