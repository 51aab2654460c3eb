"""Every numba kernel of routing, compiled (or loaded from numba's on-disk cache) in one call.

The install (Makefile), the image build (docker/Dockerfile) and the workers' warm-up all call
:func:`compile_kernels`, so a kernel added to routing is compiled ahead of every plan in one
place, not in whichever of the three remembered it.
"""

from __future__ import annotations

from routing.bounds.colgen import compile_kernels as _compile_bound_kernels
from routing.exact.columns import compile_kernels as _compile_subset_dp


def compile_kernels() -> None:
    """Compile the column-generation bound's pricing kernels and the exact subset DP."""
    _compile_bound_kernels()
    _compile_subset_dp()
