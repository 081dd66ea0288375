"""The numeric core: numba-compiled stepping on plain SI floats and numpy arrays.

Nothing here validates, reads files or plots; :mod:`ehsa.simulation` calls down into it.
"""
