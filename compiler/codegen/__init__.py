"""Code generation: readable, deterministic Python/NumPy modules (DESIGN.md, "Generated code")."""
from .forward import generate_forward

__all__ = ["generate_forward"]
