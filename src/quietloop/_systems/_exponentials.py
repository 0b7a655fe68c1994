"""Exact discretization helpers built on the matrix exponential.

For ``x' = A x + B g(t)`` over one step of length ``dt`` with ``g`` a
polynomial in the normalised time ``theta = (t - t_k) / dt``,

.. math::

    x_{k+1} = e^{A dt} x_k + \\sum_p \\Psi_p g_p, \\qquad
    \\Psi_p = \\int_0^1 e^{A dt (1 - \\theta)} B\\, dt\\, \\theta^p\\, d\\theta,

where ``g(theta) = sum_p g_p theta^p``.  All ``Psi_p`` come from one matrix
exponential of the augmented matrix (Van Loan's construction, as in
``scipy.signal.cont2discrete`` for ZOH/FOH)::

        [ A dt   B dt   0  ...  0 ]
        [  0      0     I  ...  0 ]
    M = [  :             .      : ]      expm(M)[0, 1 + p] = Psi_p / p!
        [  0      0     0  ...  I ]
        [  0      0     0  ...  0 ]

because the lower block chain generates ``theta^p / p!`` exactly.  Working in
normalised time keeps ``M`` well scaled whatever ``dt`` is, and the
exponential is exact for stiff ``A`` (eigenvalues far in the left half-plane).

A polynomial given by its values at nodes ``theta_j`` (Lagrange
interpolation) turns into weights ``Gamma_j = sum_p Psi_p V^{-1}[p, j]``
with the Vandermonde matrix ``V[j, p] = theta_j^p``.
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np
from scipy.linalg import expm

__all__ = ["TONE_RTOL", "augmented_exponential", "lagrange_step_weights", "multiple_step",
           "polynomial_input_integrals", "stencil_weights", "step_integrals", "tone_integrals",
           "vandermonde_inverse"]


def polynomial_input_integrals(
    A: np.ndarray, B: np.ndarray, dt: float, degree: int
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Propagator and input integrals over one step.

    Parameters
    ----------
    A : ndarray, shape (..., n, n)
        One system matrix, or a stack of them (leading axes).
    B : ndarray, shape (..., n, m)
    dt : float
        Step in seconds.
    degree : int
        Highest power ``p`` of the normalised time (0 = zero-order hold).

    Returns
    -------
    Phi : ndarray, shape (..., n, n)
        ``expm(A dt)``.
    Psi : list of ndarray, each (..., n, m)
        ``Psi_p`` for ``p = 0..degree`` as defined in the module docstring.

    Notes
    -----
    A stack is exponentiated in one call (scipy's ``expm`` takes stacks), which is
    what makes the batch's per-plant discretization cheap.
    """
    n, m = B.shape[-2:]
    return step_integrals(augmented_exponential(A, B, dt, degree), n, m, degree)


def augmented_exponential(A: np.ndarray, B: np.ndarray, dt: float, degree: int) -> np.ndarray:
    """``expm(M)`` of the augmented matrix of the module docstring, shape (..., size, size).

    Parameters
    ----------
    A : ndarray, shape (..., n, n)
    B : ndarray, shape (..., n, m)
    dt : float
        Step in seconds.
    degree : int
        Highest power of the normalised time.

    Returns
    -------
    ndarray
        ``size = n + (degree + 1) m``; :func:`step_integrals` reads ``Phi`` and ``Psi`` off it.
    """
    n, m = B.shape[-2:]
    lead = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    size = n + (degree + 1) * m
    M = np.zeros((*lead, size, size), dtype=np.result_type(A, B, float))
    M[..., :n, :n] = A * dt
    M[..., :n, n: n + m] = B * dt
    for p in range(degree):
        r = n + p * m
        M[..., r: r + m, r + m: r + 2 * m] = np.eye(m)
    return expm(M)


def step_integrals(E: np.ndarray, n: int, m: int, degree: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """``Phi`` and ``Psi_0..Psi_degree`` from :func:`augmented_exponential`'s result.

    Parameters
    ----------
    E : ndarray, shape (..., size, size)
    n, m : int
        States and inputs.
    degree : int
        Highest power of the normalised time.

    Returns
    -------
    Phi : ndarray, shape (..., n, n)
    Psi : list of ndarray, each (..., n, m)
    """
    Phi = E[..., :n, :n]
    Psi = [E[..., :n, n + p * m: n + (p + 1) * m] * factorial(p) for p in range(degree + 1)]
    return Phi, Psi


def multiple_step(E: np.ndarray, n: int, m: int, degree: int, k: int) -> np.ndarray:
    """:func:`augmented_exponential` for the step ``k dt`` from the one for ``dt``.

    With ``S_h = diag(I_n, I_m, h I_m, h^2 I_m, ...)`` the augmented matrix is
    ``S_h (G h) S_h^-1`` for one generator ``G`` (the chain in absolute time), so
    ``expm(M(k dt)) = D expm(M(dt))^k D^-1`` with ``D = diag(I_n, I_m, k I_m, k^2 I_m, ...)``:
    ``k`` a power of matrix products (by squaring), no second exponential.

    Parameters
    ----------
    E : ndarray, shape (..., size, size)
        ``augmented_exponential(A, B, dt, degree)``.
    n, m : int
        States and inputs.
    degree : int
        Highest power of the normalised time.
    k : int
        Step multiple, >= 1.

    Returns
    -------
    ndarray, shape (..., size, size)
    """
    power, base, left = None, E, int(k)
    while left:  # binary powering: each stacked product is one matrix product per loop
        if left & 1:
            power = base if power is None else power @ base
        left >>= 1
        if left:
            base = base @ base
    d = np.concatenate([np.ones(n)] + [np.full(m, float(k) ** p) for p in range(degree + 1)])
    return power * d[:, None] / d[None, :]


def lagrange_step_weights(
    A: np.ndarray, B: np.ndarray, dt: float, nodes: np.ndarray
) -> np.ndarray:
    """Weights of nodal values for an input interpolated over one step.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        Step in seconds.
    nodes : ndarray, shape (r,)
        Interpolation nodes in units of ``dt`` relative to the step start
        (e.g. ``[-1, 0, 1, 2]`` for a centred cubic).

    Returns
    -------
    ndarray, shape (r, n, m)
        ``Gamma_j`` such that the input's contribution to ``x_{k+1}`` is
        ``sum_j Gamma_j g(t_k + nodes_j dt)``.
    """
    return stencil_weights(A, B, dt, [np.asarray(nodes, dtype=float)])[1][0]


def stencil_weights(
    A: np.ndarray, B: np.ndarray, dt: float, node_sets: list[np.ndarray]
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Propagator and Lagrange weights for several node sets from ONE exponential.

    The integrals ``Psi_p`` do not depend on the nodes, so every stencil's
    weights follow from the same ``Psi_0..Psi_{r-1}`` (``r`` = largest set).
    ``A`` and ``B`` may be stacks (leading axes), as in
    :func:`polynomial_input_integrals`.

    Returns
    -------
    Phi : ndarray, shape (..., n, n)
    weights : list of ndarray, each (..., len(nodes), n, m)
    """
    sets = [tuple(float(v) for v in np.asarray(ns, dtype=float)) for ns in node_sets]
    degree = max(len(ns) for ns in sets) - 1
    Phi, Psi = polynomial_input_integrals(A, B, dt, degree)
    P = np.stack(Psi, axis=-3)  # (..., degree + 1, n, m)
    out = []
    for ns in sets:
        Vinv = vandermonde_inverse(ns)  # a_p = sum_j Vinv[p, j] g_j
        out.append(np.einsum("pj,...pnm->...jnm", Vinv, P[..., : len(ns), :, :]))
    return Phi, out


@lru_cache(maxsize=256)
def vandermonde_inverse(nodes: tuple[float, ...]) -> np.ndarray:
    """Inverse of the increasing Vandermonde matrix of ``nodes`` (cached: it depends on them only).

    Parameters
    ----------
    nodes : tuple of float
        Interpolation nodes; ``a_p = sum_j inv[p, j] g_j`` are the coefficients of the
        polynomial through the values ``g_j``.

    Returns
    -------
    ndarray, shape (len(nodes), len(nodes)), read-only
    """
    inv = np.linalg.inv(np.vander(np.array(nodes), len(nodes), increasing=True))
    inv.flags.writeable = False
    return inv


#: largest estimated rounding error of the resolvent form of :func:`tone_integrals`, relative to
#: the integral's size; a plant and tone above it take the exponential instead
TONE_RTOL = 1e-10


def tone_integrals(A: np.ndarray, B: np.ndarray, Phi: np.ndarray, dt: float,
                   omegas: np.ndarray) -> np.ndarray:
    """``W_i = int_0^dt e^{A (dt - s)} B e^{j w_i s} ds`` for each loop of a stack and tone.

    From the identity ``(j w I - A) W_i = (e^{j w dt} I - Phi) B`` with ``Phi = e^{A dt}``
    (differentiate ``e^{A (dt - s)} e^{j w s}`` and integrate over the step): one complex
    ``n x n`` inverse a loop and tone instead of an exponential of size ``n + k m``.  The form
    loses accuracy when ``j w`` nears an eigenvalue of ``A`` (or both ``w dt`` and ``A dt``
    are tiny); its rounding error is estimated from the inverse's norm,
    ``eps ||M^-1|| (||M|| ||W|| + (1 + ||Phi||) ||B||)`` for ``M = j w I - A``, and each loop
    whose estimate exceeds :data:`TONE_RTOL` times ``||W||`` for some tone takes the augmented
    exponential ``expm([[A dt, B dt, ...], [0, j w_1 dt I, ...], ...])`` instead (Van Loan's
    construction, as before).  A loop's result depends on that loop alone.

    Parameters
    ----------
    A : ndarray, shape (P, n, n)
    B : ndarray, shape (P, n, m)
    Phi : ndarray, shape (P, n, n)
        ``expm(A dt)``.
    dt : float
    omegas : ndarray, shape (k,)

    Returns
    -------
    ndarray, shape (P, k, n, m), complex
    """
    P, n, m = B.shape
    k = omegas.size
    W = np.zeros((P, k, n, m), dtype=complex)
    exact = np.zeros(P, dtype=bool)  # loops the resolvent form does not suit
    eye = np.eye(n)
    eps = np.finfo(float).eps
    norm_b = np.linalg.norm(B, axis=(1, 2))
    norm_phi = np.linalg.norm(Phi, axis=(1, 2))
    for i, w in enumerate(omegas):
        M = 1j * w * eye - A
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError:  # a singular member: loop by loop, it takes the exponential
            Minv = np.empty_like(M)
            for p in range(P):
                try:
                    Minv[p] = np.linalg.inv(M[p])
                except np.linalg.LinAlgError:
                    Minv[p], exact[p] = 0.0, True
        Wi = Minv @ ((np.exp(1j * w * dt) * eye - Phi) @ B)
        size = np.linalg.norm(Wi, axis=(1, 2))
        with np.errstate(invalid="ignore", over="ignore"):
            est = eps * np.linalg.norm(Minv, axis=(1, 2)) * (
                np.linalg.norm(M, axis=(1, 2)) * size + (1.0 + norm_phi) * norm_b)
            exact |= ~(est <= TONE_RTOL * size)
        W[:, i] = Wi
    sel = np.flatnonzero(exact)
    if sel.size:
        size = n + k * m
        big = np.zeros((sel.size, size, size), dtype=complex)
        big[:, :n, :n] = A[sel] * dt
        for i, w in enumerate(omegas):
            big[:, :n, n + i * m: n + (i + 1) * m] = B[sel] * dt
            big[:, n + i * m: n + (i + 1) * m, n + i * m: n + (i + 1) * m] = 1j * w * dt * np.eye(m)
        top = expm(big)[:, :n, n:]  # (., n, k m)
        W[sel] = np.moveaxis(top.reshape(sel.size, n, k, m), 2, 1)
    return W
