"""The `box` family: a uniform kernel of the Gaussian's variance (half-width sqrt(3) sigma), with
the distance-to-singularity truncation for singular functions and Appendix C's periodic formulas
for fract, floor and the remainder. Formulas in `_kernel_forms`."""

from ._compact import register_compact

register_compact("box")
