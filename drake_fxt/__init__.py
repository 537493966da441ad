"""drake-fxt: the adaptive neural fixed-time sliding mode controller as Drake systems.

``drake_fxt.MakeFixedTimeController(plant, params)`` is the paper's controller
as a Diagram to add to your own builder; ``drake_fxt.MakeClosedLoop(config)``
builds a whole configured closed loop.  The equations are in
:mod:`drake_fxt.math`, the controllers in :mod:`drake_fxt.controllers`.
"""

__version__ = "0.1.0"

#: Names this package gives on first use (importing pydrake only then keeps the CLI fast).
_LAZY = {"MakeFixedTimeController": "drake_fxt.controllers.paper",
         "MakeClosedLoop": "drake_fxt.closed_loop"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib  # lazy: keeps --help fast

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'drake_fxt' has no attribute {name!r}")
