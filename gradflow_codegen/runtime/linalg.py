"""The test of "F is singular" before any C exists: Gaussian elimination with partial
pivoting, as the C law's ``eliminate`` (runtime/c/gradflow_law.c) does it, with the same
tolerance. The basis choice and ``check`` run it while a package is being derived (and on
machines without a C compiler); every solve of a package runs in C.
tests/test_runtime.py holds the two to the same decision on matrices either side of the
tolerance."""

from __future__ import annotations

import numpy as np

from .constants import SINGULAR_TOL


def _eliminate(A: np.ndarray) -> bool:
    """Forward elimination with partial pivoting, in place, over the k columns of A (n x k,
    k <= n); False when a pivot is not above SINGULAR_TOL times the largest entry of A or a
    value is not finite."""
    if not np.all(np.isfinite(A)):
        return False
    scale = float(np.max(np.abs(A), initial=0.0))
    for k in range(A.shape[1]):
        pivot = k + int(np.argmax(np.abs(A[k:, k])))
        if not abs(A[pivot, k]) > SINGULAR_TOL * scale:
            return False
        if pivot != k:
            A[[k, pivot]] = A[[pivot, k]]
        factors = A[k + 1:, k] / A[k, k]
        A[k + 1:, k:] -= np.outer(factors, A[k, k:])
    return True


def is_singular(F: np.ndarray) -> bool:
    """The one test of "F is singular or ill-conditioned": a pivot of Gaussian elimination
    with partial pivoting at most SINGULAR_TOL times the largest entry, or a value not
    finite. For a tall n x k matrix (k <= n): whether its columns are dependent."""
    return not _eliminate(np.array(F, dtype=np.float64))

