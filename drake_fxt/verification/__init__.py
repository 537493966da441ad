"""Numerical checks of the paper's Lyapunov inequalities and settling-time bounds."""
