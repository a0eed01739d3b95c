"""The one test of "F is singular", in Python: Gaussian elimination with partial pivoting,
as the generated C does it (``<name>_solve_coefficients``), with the same tolerance. The
basis choice and ``check`` use it before any C exists."""

from __future__ import annotations

import numpy as np

from .constants import SINGULAR_TOL


def _eliminate(A: np.ndarray, y: np.ndarray | None) -> bool:
    """Forward elimination with partial pivoting, in place, over the k columns of A (n x k,
    k <= n) and the right-hand side y (or None); False when a pivot is not above
    SINGULAR_TOL times the largest entry of A or a value is not finite."""
    if not np.all(np.isfinite(A)) or (y is not None and not np.all(np.isfinite(y))):
        return False
    scale = float(np.max(np.abs(A), initial=0.0))
    for k in range(A.shape[1]):
        pivot = k + int(np.argmax(np.abs(A[k:, k])))
        if not abs(A[pivot, k]) > SINGULAR_TOL * scale:
            return False
        if pivot != k:
            A[[k, pivot]] = A[[pivot, k]]
            if y is not None:
                y[[k, pivot]] = y[[pivot, k]]
        factors = A[k + 1:, k] / A[k, k]
        A[k + 1:, k:] -= np.outer(factors, A[k, k:])
        if y is not None:
            y[k + 1:] -= factors * y[k]
    return True


def solve_checked(F: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """Solve F y = rhs by Gaussian elimination with partial pivoting, as the C loop does;
    None when F is singular or ill-conditioned (see :func:`is_singular`) or y not finite."""
    A = np.array(F, dtype=np.float64)
    y = np.array(rhs, dtype=np.float64).reshape(-1)
    if not _eliminate(A, y):
        return None
    for k in range(len(y) - 1, -1, -1):
        y[k] = (y[k] - A[k, k + 1:] @ y[k + 1:]) / A[k, k]
    return y if np.all(np.isfinite(y)) else None


def is_singular(F: np.ndarray) -> bool:
    """The one test of "F is singular or ill-conditioned": a pivot of Gaussian elimination
    with partial pivoting at most SINGULAR_TOL times the largest entry, or a value not
    finite. For a tall n x k matrix (k <= n): whether its columns are dependent."""
    return not _eliminate(np.array(F, dtype=np.float64), None)

