"""drake-fxt: the adaptive neural fixed-time sliding mode controller as Drake systems.

The paper's equations are in :mod:`drake_fxt.math`, the Drake systems in
:mod:`drake_fxt.systems`, the diagram factory in :mod:`drake_fxt.closed_loop`
and the Simulator run in :mod:`drake_fxt.run`.
"""

__version__ = "0.1.0"
