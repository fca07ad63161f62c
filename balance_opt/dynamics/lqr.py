"""The default controller: LQR about a standing pose.

State ordering everywhere: ``x = (q, dq)`` with q [rad] and dq [rad/s], length 2n.
The default law is ``tau = Phi(q_ref) - K (x - x_ref)`` [N m] with ``x_ref = (q_ref, 0)``,
K the LQR gain of the linearisation of Eq. (1) about ``(q_ref, 0, Phi(q_ref))``.
The paper's weights: ``Q = diag(1 I_n, 0 I_n)``, ``R = 0.1 I_n``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg

from balance_opt.dynamics.model import Model
from balance_opt.errors import ControlError

__all__ = ["LQR", "linearise", "lqr_gain", "link_angle_map", "riccati", "RICCATI_RESIDUAL"]


def linearise(model: Model, q_ref) -> tuple[np.ndarray, np.ndarray]:
    """A, B of ``d/dt x = A (x - x_ref) + B (tau - Phi(q_ref))`` about the rest pose q_ref."""
    q_ref = np.asarray(q_ref, dtype=float).reshape(model.n)
    return model.linearised(q_ref, np.zeros(model.n), model.Phi(q_ref))


def link_angle_map(signs) -> np.ndarray:
    """L with phi = L q: the absolute link angles from the relative joint angles, L[i, k] = s_k for k <= i."""
    n = len(signs)
    return np.tril(np.ones((n, n))) * np.asarray(signs, dtype=float)[None, :]


RICCATI_RESIDUAL = 1e-10  # the largest relative residual of the Schur solution kept (else scipy's solver decides)


def riccati(A, B, Q, R) -> np.ndarray | None:
    """The stabilising solution X of A^T X + X A - X B R^-1 B^T X + Q = 0 by the ordered real Schur form of
    the Hamiltonian [[A, -B R^-1 B^T], [-Q, -A^T]] (X = U21 U11^-1 of its stable invariant subspace), refined by
    one Newton-Kleinman step (a Lyapunov solve with the closed loop of that X); None where the Hamiltonian has
    not n stable eigenvalues, U11 is singular, or the refined X leaves a relative residual above
    :data:`RICCATI_RESIDUAL`.

    For a 6 x 6 system it costs about a sixth of scipy's ``solve_continuous_are`` (which balances the
    pencil and validates its arguments at every call, 1.5 ms of a 1.75 ms simulator set-up), and its
    residual is smaller (7e-13 against 4e-11 relative on 300 Atlas poses).
    """
    n = A.shape[0]
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        return None
    RiBt = np.linalg.solve(R, B.T)
    H = np.block([[A, -B @ RiBt], [-Q, -A.T]])
    try:
        _, Z, stable = scipy.linalg.schur(H, output="real", sort="lhp", check_finite=False)
        if stable != n:
            return None
        X0 = np.linalg.solve(Z[:n, :n].T, Z[n:, :n].T).T
        K = RiBt @ (0.5 * (X0 + X0.T))
        refined = _lyapunov((A - B @ K).T, -(Q + K.T @ R @ K))
    except (ValueError, np.linalg.LinAlgError):
        return None
    if refined is None:
        return None
    X = 0.5 * (refined + refined.T)
    residual = A.T @ X + X @ A - X @ B @ (RiBt @ X) + Q
    if not np.all(np.isfinite(X)) or np.abs(residual).max() > RICCATI_RESIDUAL * max(1.0, np.abs(X).max()):
        return None
    return X


_TRSYL = scipy.linalg.lapack.dtrsyl  # the real triangular Sylvester solver: op(A) X + isgn X op(B) = scale C


def _lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """X with ``a X + X a^T = q`` (real, finite arguments) by the Bartels-Stewart method, as scipy's
    ``solve_continuous_lyapunov`` (the real Schur form of a, then LAPACK's triangular Sylvester solver) without
    its argument checks (a third of its time here); None where a and -a^T share an eigenvalue (trsyl's
    info 1), LAPACK refuses, or trsyl scaled the right-hand side down to avoid an overflow (its solution is
    then of a size no stabilising design has)."""
    r, u = scipy.linalg.schur(a, output="real", check_finite=False)
    y, scale, info = _TRSYL(r, r, u.T @ q @ u, tranb="T")  # r y + y r^T = scale (u^T q u)
    if info != 0 or scale != 1.0:
        return None
    return u @ y @ u.T


def lqr_gain(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """K = R^-1 B^T X and the closed-loop eigenvalues eig(A - B K) [1/s], X the stabilising
    solution of the continuous algebraic Riccati equation A^T X + X A - X B R^-1 B^T X + Q = 0.

    X comes from :func:`riccati`, or where that finds none from scipy's ``solve_continuous_are``,
    which python-control's ``lqr(A, B, Q, R, method="scipy")`` calls (its import costs about
    1.8 s of CPU per process); raises ``ValueError`` or ``LinAlgError`` where scipy finds no
    stabilising solution either."""
    X = riccati(A, B, Q, R)
    if X is None:
        X = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ X)
    return K, np.linalg.eigvals(A - B @ K)


@lru_cache(maxsize=64)
def _weights_problem(Q_bytes: bytes, R_bytes: bytes, n: int) -> str | None:
    """What is wrong with the weights Q (2n x 2n) and R (n x n) given by their bytes (float64, C order), or
    None: Q finite, symmetric positive semi-definite; R finite, symmetric positive definite."""
    Q = np.frombuffer(Q_bytes).reshape(2 * n, 2 * n)
    R = np.frombuffer(R_bytes).reshape(n, n)
    if (not (np.all(np.isfinite(Q)) and np.allclose(Q, Q.T))
            or np.linalg.eigvalsh(Q).min() < -1e-12 * max(1.0, np.abs(Q).max())):
        return "Q must be a finite, symmetric positive semi-definite matrix; check the state weights"
    if not (np.all(np.isfinite(R)) and np.allclose(R, R.T)) or np.linalg.eigvalsh(R).min() <= 0:
        return "R must be a finite, symmetric positive definite matrix (a positive weight on every torque)"
    return None


@dataclass(frozen=True)
class LQR:
    """The default controller: LQR about the rest pose ``q_ref``.

    ``tau = Phi(q_ref) - K (x - x_ref)`` [N m] for the state ``x = (q, dq)``, K the LQR gain of the
    linearisation of Eq. (1) about ``(q_ref, 0, Phi(q_ref))``. Calling the controller gives the torques.

    Parameters
    ----------
    model : Model
        The robot's dynamics.
    q_ref : array_like
        Setpoint pose [rad], shape (n,).
    Q, R : ndarray, optional
        State and torque weights [-], shapes (2n, 2n) and (n, n): Q symmetric positive semi-definite,
        R symmetric positive definite; default the paper's ``diag(1 I, 0 I)`` and ``0.1 I``.
    coordinates : {"relative", "absolute"}
        What Q and R weigh: ``relative`` (the paper's Eq. (1)): the joint angles q, rates dq
        and the torques tau conjugate to q; ``absolute``: the link angles phi = L q
        (``phi_i = sum_{k<=i} s_k q_k``), their rates, and the torques conjugate to phi,
        ``tau_phi = L^-T tau``, as models written in segment angles weigh them. The gain K
        always acts on x = (q, dq) and gives tau.

    Attributes
    ----------
    K : ndarray
        The gain, shape (n, 2n) [N m/rad | N m s/rad].
    tau_ref : ndarray
        The steady torque ``Phi(q_ref)`` [N m], shape (n,).
    A, B : ndarray
        The linearisation ``d/dt x = A (x - x_ref) + B (tau - tau_ref)``, shapes (2n, 2n) and (2n, n),
        in the SI units of x (rad, rad/s) and tau (N m).
    poles : ndarray
        The closed-loop eigenvalues, eig(A - B K) [1/s], shape (2n,), all with negative real parts.

    Raises
    ------
    ControlError
        Weights of the wrong shape or not (semi-)definite, an unknown ``coordinates``, a linearisation
        that is not stabilisable, or a closed loop that is not stable.

    Examples
    --------
    >>> import numpy as np
    >>> from balance_opt import LQR, Model, Robot
    >>> model = Model(Robot.atlas())
    >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
    >>> law = LQR(model, q)
    >>> law.K.shape, bool(np.all(law.poles.real < 0))
    ((3, 6), True)
    >>> bool(np.allclose(law(np.r_[q, 0, 0, 0]), model.Phi(q)))  # at the setpoint: the steady torque
    True
    """

    model: Model
    q_ref: np.ndarray
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    coordinates: str = "relative"
    K: np.ndarray = field(init=False)
    tau_ref: np.ndarray = field(init=False)
    A: np.ndarray = field(init=False)
    B: np.ndarray = field(init=False)
    poles: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.model.n
        q_ref = np.asarray(self.q_ref, dtype=float).reshape(n)
        Q = np.diag(np.r_[np.ones(n), np.zeros(n)]) if self.Q is None else np.asarray(self.Q, dtype=float)
        R = 0.1 * np.eye(n) if self.R is None else np.asarray(self.R, dtype=float)
        if Q.shape != (2 * n, 2 * n) or R.shape != (n, n):
            raise ControlError(f"Q must be {2*n}x{2*n} and R {n}x{n} for this {n}-link model; "
                               f"got {Q.shape} and {R.shape}")
        problem = _weights_problem(Q.tobytes(), R.tobytes(), n)  # once per pair of weights, not per pose
        if problem:
            raise ControlError(problem)
        if self.coordinates not in ("relative", "absolute"):
            raise ControlError(f"coordinates must be 'relative' (joint angles) or 'absolute' (link angles), "
                               f"got {self.coordinates!r}")
        if self.coordinates == "absolute":
            # x_phi = T x with T = diag(L, L); tau = L^T tau_phi, so the same costs in x and tau are
            # T^T Q T and L^-1 R L^-T
            L = link_angle_map(self.model.signs)
            T = scipy.linalg.block_diag(L, L)
            Linv = np.linalg.inv(L)
            Q_x, R_tau = T.T @ Q @ T, Linv @ R @ Linv.T
        else:
            Q_x, R_tau = Q, R
        A, B = linearise(self.model, q_ref)
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(B)):
            raise ControlError(f"the linearisation at q_ref={q_ref.tolist()} is not finite; choose another pose")
        try:
            K, poles = lqr_gain(A, B, Q_x, 0.5 * (R_tau + R_tau.T))
        except (ValueError, np.linalg.LinAlgError) as exc:  # scipy's "no stabilising solution" and friends
            raise ControlError(
                f"no LQR gain at q_ref={np.round(q_ref, 6).tolist()}: the linearisation is not stabilisable "
                f"or Q is not detectable ({exc}); check the pose and the weights Q, R"
            ) from None
        K = np.asarray(K, dtype=float)
        poles = np.asarray(poles)
        if not np.all(poles.real < 0):
            raise ControlError(f"the LQR closed loop at q_ref={q_ref.tolist()} is not stable (poles {poles}); "
                               "check Q, R")
        object.__setattr__(self, "q_ref", q_ref)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "poles", poles)
        object.__setattr__(self, "tau_ref", np.asarray(self.model.Phi(q_ref), dtype=float).reshape(n))

    @property
    def x_ref(self) -> np.ndarray:
        """The setpoint state ``(q_ref, 0)``: [rad] and [rad/s], shape (2n,)."""
        return np.r_[self.q_ref, np.zeros(self.model.n)]

    def __call__(self, x) -> np.ndarray:
        """The default torques for the state x = (q, dq).

        Parameters
        ----------
        x : array_like
            The state: q [rad] then dq [rad/s], shape (2n,) or a batch (B, 2n).

        Returns
        -------
        ndarray
            ``tau_ref - K (x - x_ref)`` [N m], shape (n,) (batched: (B, n)).

        Examples
        --------
        >>> import numpy as np
        >>> from balance_opt import LQR, Model, Robot
        >>> model = Model(Robot.atlas())
        >>> q = np.array([0.3546, 1.2473, 1.6096])  # [rad]
        >>> LQR(model, q)(np.r_[q, model.push(q, 30.0)]).shape
        (3,)
        """
        x = np.asarray(x, dtype=float)
        return self.tau_ref - (x - self.x_ref) @ self.K.T
