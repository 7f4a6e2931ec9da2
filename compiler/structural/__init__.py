"""The structural algorithms of the ``structure`` pass, one per module.

``aliases`` (alias elimination), ``matching`` (maximum bipartite matching and the
Dulmage–Mendelsohn decomposition), ``blt`` (block lower triangular order by strongly connected
components), ``tearing``, ``pantelides`` (index reduction) and ``dummy_derivatives``
(Mattsson–Söderlind). All but ``aliases`` work on an incidence structure (equations × variables)
and know nothing of sympy; ``mdlsim.compiler.structure`` composes them on a model.
"""
