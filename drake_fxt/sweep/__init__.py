"""Sweeps and Monte Carlo studies: ``drake-fxt sweep SPEC``.

- :mod:`.spec`: the spec file (``base``, ``overrides``, ``grid``, ``random``,
  ``save``), its validation, the random draws and the cases with their ids;
- :mod:`.feasibility`: the gravity margin of a case, computed before it runs;
- :mod:`.engine`: the Dask engine (:func:`~.engine.run_sweep`) and the command;
- :mod:`.caseproc`: the processes, replaced every few cases, in which a worker
  runs its cases;
- :mod:`.results`: the sweep folder, the case folders and ``sweep.csv``;
- :mod:`.plots`: the figures beside ``sweep.csv``.

Importing this package imports nothing heavy (no pydrake, Dask or matplotlib):
each module imports what it needs.
"""
