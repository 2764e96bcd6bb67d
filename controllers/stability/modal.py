r"""The real modal form of Pi: Eq. 13 as one delay system per mode or complex pair.

Modal decomposition
-------------------
When ``Pi`` is diagonalisable (well-conditioned eigenvectors), the real change of coordinates
``rho = (T kron I) eta`` (``T`` from the real and imaginary parts of its eigenvectors) splits
Eq. 13 into one block per real eigenvalue (``(A, lambda b f)``) and one per complex pair
(``(I2 kron A, [[alpha, beta], [-beta, alpha]] kron b f)``), all sharing the same delay. An LMI on
the full system is feasible iff it is feasible on every block (congruence in one direction,
restriction to a block's subspace in the other), so the LMIs above are solved per block in one
problem, which is exact and scales linearly in N. The certificate is mapped back to the
original coordinates and checked there against the full ``M``, ``N`` with numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import schur
from wingman.controllers.stability.exact import mode_margin
from wingman.controllers.stability.loop import MODAL_COND_MAX, ClosedLoop


def real_modal_form(
    pi: np.ndarray, cond_max: float = MODAL_COND_MAX
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Real block-diagonalisation ``Pi T = T blockdiag(J_1, ..., J_r)`` of a coupling matrix.

    A real eigenvalue gives ``J = [[lambda]]``; a complex pair ``alpha +- j beta`` with
    eigenvector ``v_r + j v_i`` gives the columns ``v_r, v_i`` and ``J = [[alpha, beta],
    [-beta, alpha]]``.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` real matrix.
    cond_max : float, optional
        Refuse (return None) when ``T`` is worse conditioned than this (Pi close to defective).

    Returns
    -------
    tuple or None
        ``(T, [J_1, ...])``, or None when Pi has no well-conditioned real modal form.
    """
    w, v = np.linalg.eig(pi)
    scale = max(1.0, float(np.abs(w).max()))
    cols, blocks = [], []
    for lam, vec in zip(w, v.T, strict=True):
        if abs(lam.imag) <= 1e-12 * scale:
            cols.append(vec.real / np.linalg.norm(vec.real))
            blocks.append(np.array([[lam.real]]))
        elif lam.imag > 0:
            cols += [vec.real, vec.imag]
            blocks.append(np.array([[lam.real, lam.imag], [-lam.imag, lam.real]]))
    if len(cols) != pi.shape[0]:
        return None
    t = np.column_stack(cols)
    if not np.all(np.isfinite(t)) or np.linalg.cond(t) > cond_max:
        return None
    j = np.zeros_like(pi, dtype=float)
    k = 0
    for b in blocks:
        j[k : k + len(b), k : k + len(b)] = b
        k += len(b)
    if np.linalg.norm(pi @ t - t @ j) > 1e-9 * scale * np.linalg.norm(t):
        return None
    return t, blocks


def real_schur_blocks(pi: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Diagonal blocks of the real Schur form ``Pi = Z T Z^T`` (``T`` quasi upper triangular).

    Always exists and ``Z`` is orthogonal, unlike the modal form of a defective Pi (a chain).

    Returns
    -------
    tuple
        ``(Z, [T_11, T_22, ...])``: 1x1 blocks for real eigenvalues, 2x2 for complex pairs.
    """
    t, z = schur(pi, output="real")
    blocks, k, size = [], 0, t.shape[0]
    tol = 1e-12 * max(1.0, float(np.abs(t).max()))
    while k < size:
        width = 2 if k + 1 < size and abs(t[k + 1, k]) > tol else 1
        blocks.append(t[k : k + width, k : k + width].copy())
        k += width
    return z, blocks


def _block_diagonal(mats: Sequence[np.ndarray]) -> np.ndarray:
    """Square matrices placed along the diagonal of a zero matrix."""
    size = sum(x.shape[0] for x in mats)
    out = np.zeros((size, size))
    k = 0
    for x in mats:
        out[k : k + x.shape[0], k : k + x.shape[0]] = x
        k += x.shape[0]
    return out


def _block_key(m: np.ndarray, n: np.ndarray) -> tuple[bytes, bytes]:
    """What makes two blocks the same LMI (to 12 decimals; certificates are checked anyway)."""
    return np.round(m, 12).tobytes(), np.round(n, 12).tobytes()


@dataclass(frozen=True)
class DelaySystem:
    """``rho' = M rho - N rho(t - tau)`` with a block-diagonal form used to solve LMIs.

    Attributes
    ----------
    m, n : numpy.ndarray
        The full ``(D, D)`` matrices (certificates are checked against them).
    blocks : tuple of (numpy.ndarray, numpy.ndarray)
        ``(M_i, N_i)`` of the decoupled blocks, in the order of ``eta``.
    transform : numpy.ndarray
        ``(D, D)`` change of coordinates ``rho = transform @ eta``.
    block_margins_s : tuple of float
        Exact delay margin of each block (empty when unknown); the smallest is bisected first.
    triangular : bool
        True when the blocks are the diagonal of Pi's real Schur form (Pi defective, as for a
        chain, or with no well-conditioned modal form): ``m`` and ``n`` are then the
        block-diagonal part in Schur coordinates and ``transform`` the identity. The
        characteristic quasi-polynomial of a block-triangular system is the product of its
        blocks', and a cascade of uniformly exponentially stable linear systems is one, so a
        certificate of every block certifies the loop, for a constant and a time-varying delay.
    """

    m: np.ndarray
    n: np.ndarray
    blocks: tuple[tuple[np.ndarray, np.ndarray], ...]
    transform: np.ndarray
    block_margins_s: tuple[float, ...] = ()
    triangular: bool = False

    @property
    def distinct_blocks(self) -> int:
        """How many of the blocks differ (equal blocks share one LMI: :class:`_BlockLmi`)."""
        return len({_block_key(m, n) for m, n in self.blocks})

    @property
    def critical_block(self) -> int | None:
        """Index of the block with the smallest exact margin (None if unknown or one block)."""
        if len(self.blocks) < 2 or len(self.block_margins_s) != len(self.blocks):
            return None
        return int(np.argmin(self.block_margins_s))

    @classmethod
    def plain(cls, m: np.ndarray, n: np.ndarray) -> DelaySystem:
        """One block: the system as given (no decomposition)."""
        return cls(m, n, ((m, n),), np.eye(m.shape[0]))

    @classmethod
    def from_loop(cls, loop: ClosedLoop, modal: bool = True) -> DelaySystem:
        """The loop of Eq. 13, split per mode of Pi when Pi has a real modal form.

        Parameters
        ----------
        loop : ClosedLoop
            The per-axis closed loop (with its lag, if any).
        modal : bool, optional
            False keeps the full system as one block.

        Returns
        -------
        DelaySystem
            Blocks per real mode or complex pair of Pi, or, when Pi has no well-conditioned real
            modal form (:func:`real_modal_form`), the diagonal blocks of its real Schur form.
        """
        dec = real_modal_form(loop.pi) if modal else None
        triangular = dec is None and modal
        if dec is None and not triangular:
            return cls.plain(loop.m, loop.n)
        t_pi, js = real_schur_blocks(loop.pi) if triangular else dec
        a, b, f = loop.axis_model()
        blocks = tuple((np.kron(np.eye(len(j)), a), np.kron(j, b @ f)) for j in js)
        margins = tuple(
            mode_margin(
                complex(max(np.linalg.eigvals(j), key=lambda z: z.imag)),
                loop.position_gain,
                loop.velocity_gain,
                loop.lag_s,
            ).delay_margin_s
            for j in js
        )
        if triangular:
            m, n = (_block_diagonal([blk[k] for blk in blocks]) for k in (0, 1))
            return cls(m, n, blocks, np.eye(m.shape[0]), margins, triangular=True)
        return cls(loop.m, loop.n, blocks, np.kron(t_pi, np.eye(a.shape[0])), margins)
