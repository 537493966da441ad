"""The paper's equations as plain NumPy functions (no Drake)."""
