"""Code generation: readable, deterministic Python/NumPy modules (docs/architecture.md, "The generated-code contract")."""
from .forward import generate_forward

__all__ = ["generate_forward"]
