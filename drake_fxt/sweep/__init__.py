"""Sweeps and Monte Carlo studies: ``drake-fxt sweep SPEC``.

Importing this package imports nothing heavy (no pydrake, Dask or matplotlib).
"""
