"""Code generation: readable, deterministic Python/NumPy modules (docs/architecture.md, "The
generated-code contract"): ``forward`` and ``inverse`` write the two kinds of module,
``inverse_compiled`` the inverse's numba flavours; ``module`` holds what both share, ``emit`` the
emission of block sequences, ``printing`` sympy → text, ``names`` the identifiers."""
from .forward import generate_forward
from .inverse import generate_inverse

__all__ = ["generate_forward", "generate_inverse"]
