"""The `tent` family: a triangular kernel of the Gaussian's variance (half-width sqrt(6) sigma),
with the truncation for singular functions and, for fract / floor / round / the remainder, the
original system's bimodal-truncation rule (D7). Formulas in `_kernel_forms`."""

from ._compact import register_compact

register_compact("tent")
