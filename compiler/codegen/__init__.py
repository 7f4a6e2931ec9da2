"""Code generation: readable, deterministic Python/NumPy modules (docs/architecture.md, "The
generated-code contract"): ``forward`` and ``inverse`` write the two kinds of module,
``inverse_compiled`` the inverse's numba flavours; ``module`` holds what both share, ``emit`` the
emission of block sequences, ``printing`` sympy → text, ``layout`` the wrapping of lines,
``names`` the identifiers."""
from .forward import generate_forward
from .inverse import generate_inverse
from .module import Origin

__all__ = ["Origin", "generate_forward", "generate_inverse"]
