"""The three pressure-force forms of Sec. 2 by name, and the per-particle pressure term T each sums.

    direct     (2.19)  T = P/rho
    sqrt       (2.21)  T = sqrt(P)/rho
    symmetric  (2.23)  T = P/rho^2

physics/pressure.py sums the forms; physics/slot_data.py copies each particle's T beside its mass.
"""

from typing import Any

import warp as wp

DIRECT = wp.constant(0)
SQRT = wp.constant(1)
SYMMETRIC = wp.constant(2)
FORM_IDS = {"direct": 0, "sqrt": 1, "symmetric": 2}


@wp.func
def pressure_term(form: int, p: Any, rho: Any):
    """T of the form: P/rho (2.19), sqrt(P)/rho (2.21), P/rho^2 (2.23)."""
    if form == SYMMETRIC:
        return p / (rho * rho)
    if form == SQRT:
        return wp.sqrt(p) / rho
    return p / rho
