"""Batched closed-form linear algebra of 3x3 matrices, shape (N, 3, 3).

Every function works element-wise on numpy arrays (no per-matrix Python loop, no LAPACK call),
so it runs at numpy ufunc speed over millions of matrices; this is the hot path of the workspace,
conditioning and singularity maps.

Singular values
---------------
The squared singular values of ``M`` are the eigenvalues of the symmetric ``S = M^T M``. The
largest eigenvalue comes from the trigonometric (Cardano/Viete) solution of the characteristic
cubic (Smith, Comm. ACM 4(4), 1961), with the cosine argument clipped so that repeated roots
never produce NaN. The two others come from invariants computed from ``M`` itself, which keeps
the smallest singular value accurate to relative precision near singular matrices (where
``S``'s smallest eigenvalue would drown in rounding):

* ``e3 = det(S) = det(M)^2``, so ``l2 l3 = e3 / l1``;
* ``e2 = l1 l2 + l1 l3 + l2 l3`` = sum of squared 2x2 minors of ``M`` (Cauchy-Binet), so
  ``l2 + l3 = (e2 - l2 l3) / l1``;
* ``sigma_3 = |det M| / (sigma_1 sigma_2)``.

Accuracy against LAPACK SVD: about 1e-15 relative for well-separated singular values; near
exactly repeated ones (the isotropic point of the Orthoglide, J_h = I) the repeated pair is
accurate to about sqrt(eps) ~ 1e-8 relative to the largest singular value (the roots of a
polynomial with a double root are sqrt-sensitive to its coefficients), which is far below
anything a workspace or conditioning criterion can see.
"""

from __future__ import annotations

import numpy as np

#: Number of matrices per chunk that keeps the closed forms' temporaries in cache (measured:
#: 16384 runs 3 to 7 times faster than one pass over 1e6 matrices).
CHUNK = 16384

__all__ = ["CHUNK", "cross", "det3", "adjugate3", "inv3", "gram3", "sym_eigvals3",
           "singular_values3", "condition_number3", "inverse_condition_number3"]


def cross(a, b) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays, either of which may be one (3,) vector; the
    dtype follows the inputs (complex steps stay complex). The components written out: cheaper
    than ``numpy.cross`` on the small stacks of the chain walks and the closure accelerations."""
    a, b = np.asarray(a), np.asarray(b)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _entries(M):
    M = np.asarray(M, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"expected matrices of shape (..., 3, 3), got {M.shape}")
    return M


def det3(M) -> np.ndarray:
    """Determinant by cofactor expansion along the first row.

    Parameters
    ----------
    M : array-like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
    """
    M = _entries(M)
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def adjugate3(M) -> np.ndarray:
    """Adjugate (transposed cofactor matrix): ``M adj(M) = det(M) I``.

    Parameters
    ----------
    M : array-like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    M = _entries(M)
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    out = np.empty(M.shape)
    out[..., 0, 0] = e * i - f * h
    out[..., 0, 1] = c * h - b * i
    out[..., 0, 2] = b * f - c * e
    out[..., 1, 0] = f * g - d * i
    out[..., 1, 1] = a * i - c * g
    out[..., 1, 2] = c * d - a * f
    out[..., 2, 0] = d * h - e * g
    out[..., 2, 1] = b * g - a * h
    out[..., 2, 2] = a * e - b * d
    return out


def inv3(M, return_det: bool = False):
    """Inverse by the adjugate formula ``adj(M) / det(M)``.

    Singular matrices give inf/NaN entries (no exception, no warning): mask them with the
    determinant, returned when ``return_det`` is True.

    Parameters
    ----------
    M : array-like, shape (..., 3, 3)
    return_det : bool

    Returns
    -------
    Minv : ndarray, shape (..., 3, 3)
    det : ndarray, shape (...), only if ``return_det``
    """
    M = _entries(M)
    adj = adjugate3(M)
    det = M[..., 0, 0] * adj[..., 0, 0] + M[..., 0, 1] * adj[..., 1, 0] + M[..., 0, 2] * adj[..., 2, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = adj * (1.0 / det)[..., None, None]
    return (inv, det) if return_det else inv


def gram3(M) -> np.ndarray:
    """The symmetric ``M^T M``, shape (..., 3, 3)."""
    M = _entries(M)
    return np.einsum("...ki,...kj->...ij", M, M)


def _sym_invariants(s00, s11, s22, s01, s02, s12):
    """Trace q, spread p and normalised determinant r of a symmetric matrix (Smith 1961)."""
    q = (s00 + s11 + s22) * (1.0 / 3.0)
    b00, b11, b22 = s00 - q, s11 - q, s22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (s01 * s01 + s02 * s02 + s12 * s12)
    p = np.sqrt(p2 * (1.0 / 6.0))
    # det(B) / p^3 with B = S - q I; = 2 cos(3 phi)
    detB = (b00 * (b11 * b22 - s12 * s12) - s01 * (s01 * b22 - s12 * s02)
            + s02 * (s01 * s12 - b11 * s02))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(p > 0.0, detB / (p * p * p) * 0.5, 0.0)
    np.clip(r, -1.0, 1.0, out=r)
    return q, p, r


def sym_eigvals3(S) -> np.ndarray:
    """Eigenvalues of symmetric 3x3 matrices, trigonometric method, sorted descending.

    Parameters
    ----------
    S : array-like, shape (..., 3, 3)
        Symmetric (only the upper triangle is read).

    Returns
    -------
    ndarray, shape (..., 3)
        ``l1 >= l2 >= l3``. Accurate to about eps * max|l| for separated roots and to about
        sqrt(eps) * spread for repeated ones (see the module docstring).
    """
    S = _entries(S)
    q, p, r = _sym_invariants(S[..., 0, 0], S[..., 1, 1], S[..., 2, 2],
                              S[..., 0, 1], S[..., 0, 2], S[..., 1, 2])
    phi = np.arccos(r) * (1.0 / 3.0)
    l1 = q + 2.0 * p * np.cos(phi)
    l3 = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    l2 = 3.0 * q - l1 - l3
    return np.stack([l1, l2, l3], -1)


def singular_values3(M, return_det: bool = False):
    """Singular values of 3x3 matrices, closed form, sorted descending.

    Parameters
    ----------
    M : array-like, shape (..., 3, 3)
    return_det : bool
        Also return ``det(M)`` (computed anyway).

    Returns
    -------
    sigma : ndarray, shape (..., 3)
        ``sigma_1 >= sigma_2 >= sigma_3 >= 0``. ``sigma_3 = |det M| / (sigma_1 sigma_2)`` is
        accurate to relative precision for near-singular matrices.
    det : ndarray, shape (...), only if ``return_det``
    """
    M = _entries(M)
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    # Gram matrix S = M^T M (upper triangle)
    s00 = a * a + d * d + g * g
    s11 = b * b + e * e + h * h
    s22 = c * c + f * f + i * i
    s01 = a * b + d * e + g * h
    s02 = a * c + d * f + g * i
    s12 = b * c + e * f + h * i
    # 2x2 minors of M (cofactors): e2 = sum of their squares, det from the first row
    c00 = e * i - f * h
    c01 = f * g - d * i
    c02 = d * h - e * g
    c10 = c * h - b * i
    c11 = a * i - c * g
    c12 = b * g - a * h
    c20 = b * f - c * e
    c21 = c * d - a * f
    c22 = a * e - b * d
    det = a * c00 + b * c01 + c * c02
    e2 = (c00 * c00 + c01 * c01 + c02 * c02 + c10 * c10 + c11 * c11 + c12 * c12
          + c20 * c20 + c21 * c21 + c22 * c22)
    e3 = det * det
    q, p, r = _sym_invariants(s00, s11, s22, s01, s02, s12)
    l1 = q + 2.0 * p * np.cos(np.arccos(r) * (1.0 / 3.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = np.maximum(l1, 0.0)
        inv_l1 = np.where(l1 > 0.0, 1.0 / l1, 0.0)
        prod23 = e3 * inv_l1                    # l2 l3
        sum23 = np.maximum((e2 - prod23) * inv_l1, 0.0)   # l2 + l3
        disc = np.sqrt(np.maximum(sum23 * sum23 - 4.0 * prod23, 0.0))
        l2 = 0.5 * (sum23 + disc)
        # guard the rounding of l1 against l2 (they may be equal)
        l2 = np.minimum(l2, l1)
        s1 = np.sqrt(l1)
        s2 = np.sqrt(l2)
        s12_ = s1 * s2
        s3 = np.where(s12_ > 0.0, np.abs(det) / s12_, 0.0)
        s3 = np.minimum(s3, s2)
    sigma = np.stack([s1, s2, s3], -1)
    return (sigma, det) if return_det else sigma


def condition_number3(M) -> np.ndarray:
    """2-norm condition number ``sigma_1 / sigma_3``, shape (...); inf for singular matrices."""
    s = singular_values3(M)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[..., 2] > 0.0, s[..., 0] / s[..., 2], np.inf)


def inverse_condition_number3(M) -> np.ndarray:
    """``1 / kappa = sigma_3 / sigma_1`` in [0, 1], shape (...); 0 for singular matrices."""
    s = singular_values3(M)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[..., 0] > 0.0, s[..., 2] / s[..., 0], 0.0)
