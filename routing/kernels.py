"""Every numba kernel of routing, compiled (or loaded from numba's on-disk cache) in one call.

The install (Makefile), the image build (docker/Dockerfile) and the workers' warm-up all call
:func:`compile_kernels`, so a kernel added to routing is compiled ahead of every plan in one
place, not in whichever of the three remembered it.
"""

from __future__ import annotations

from routing.bounds.colgen import compile_kernels as _compile_bound_kernels
from routing.exact.columns import compile_kernels as _compile_subset_dp
from routing.model.visibility import compile_kernels as _compile_visibility


def compile_kernels() -> None:
    """Compile the column-generation bound's pricing kernels, the exact subset DP and the
    leg table's visibility kernels (no-fly zones)."""
    _compile_bound_kernels()
    _compile_subset_dp()
    _compile_visibility()
