"""Optimal control (adjoint and direct collocation) and aggressive space mapping (thesis Ch 6-9)."""
