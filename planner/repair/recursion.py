"""A one-step recursion x[k+1] = F_k(x[k]) evaluated with few Python-level steps, exactly.

The passes of the timing (TOPP-RA's backward and forward passes, the phase-plane integrations of
the reference duration) are such recursions, and their state sits on a known curve most of the
way: on the caps (the controllable set, the maximum velocity curve) wherever the motion is not
ramping. Where x[k] equals the curve's value a[k], F_k(a[k]) is known for every k at once
(vectorised), so a run of steps along the curve is one slice copy; only the ramps off the curve
are stepped one by one. Every number is the one the plain loop gives, since F_k gets the same
input in both.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def anchored_recursion(start: float, anchor: np.ndarray, on_anchor: np.ndarray,
                       step: Callable[[int, float], float]) -> np.ndarray:
    """x (n+1,) with x[0] = start and x[k+1] = F_k(x[k]), k = 0..n-1.

    anchor (n+1,): the curve a[k]; NaN where F_k(a[k]) is not known. on_anchor (n,): F_k(a[k]).
    step(k, x_k): F_k(x_k) for x_k off the curve (called only there).
    """
    n = on_anchor.shape[0]
    x = np.empty(n + 1)
    x[0] = xk = start
    # the steps along the curve that leave it (NaN included): where a run along it ends
    leaves = np.flatnonzero(~(on_anchor == anchor[1:]))
    k = 0
    while k < n:
        if xk == anchor[k]:
            j = np.searchsorted(leaves, k)
            end = int(leaves[j]) if j < leaves.size else n - 1   # last step of the run
            x[k + 1:end + 2] = on_anchor[k:end + 1]
            k = end + 1
            xk = float(x[k])
        else:
            x[k + 1] = xk = step(k, xk)
            k += 1
    return x
