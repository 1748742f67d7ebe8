"""A limited-memory BFGS Hessian for scipy's trust-constr (``HessianUpdateStrategy``):
the compact representation of Byrd, Nocedal and Schnabel (1994),

    B = γ I - W M⁻¹ Wᵀ,   W = [γ S, Y],   M = [[γ SᵀS, L], [Lᵀ, -D]]

over the last ``memory`` pairs (s, y) (L the strictly lower part of SᵀY, D its diagonal,
γ = yᵀy / sᵀy of the newest pair). Products cost O(n·m); the dense BFGS of scipy costs
O(n²) memory and time, which is what this replaces at ~1000 gains. Pairs with
sᵀy ≤ 1e-10 |s| |y| (no positive curvature) are skipped, so B stays positive definite.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import HessianUpdateStrategy


class LBFGS(HessianUpdateStrategy):
    def __init__(self, memory: int = 10, init_scale: float = 1.0):
        self.memory = memory
        self.init_scale = init_scale

    def initialize(self, n, approx_type):
        if approx_type != "hess":
            raise ValueError("LBFGS approximates the Hessian only")
        self.n = n
        self.S: list[np.ndarray] = []
        self.Y: list[np.ndarray] = []
        self.gamma = float(self.init_scale)
        self._mid = None

    def update(self, delta_x, delta_grad):
        s = np.asarray(delta_x, float)
        y = np.asarray(delta_grad, float)
        sy = float(s @ y)
        if not sy > 1e-10 * np.linalg.norm(s) * np.linalg.norm(y):
            return
        self.S.append(s)
        self.Y.append(y)
        if len(self.S) > self.memory:
            self.S.pop(0)
            self.Y.pop(0)
        self.gamma = float(y @ y) / sy
        S, Y = np.array(self.S).T, np.array(self.Y).T
        SY = S.T @ Y
        L = np.tril(SY, -1)
        D = np.diag(np.diag(SY))
        M = np.block([[self.gamma * (S.T @ S), L], [L.T, -D]])
        self._W = np.hstack([self.gamma * S, Y])
        self._mid = np.linalg.inv(M)

    def dot(self, p):
        p = np.asarray(p, float)
        out = self.gamma * p
        if self._mid is not None:
            out = out - self._W @ (self._mid @ (self._W.T @ p))
        return out

    def get_matrix(self):
        B = self.gamma * np.eye(self.n)
        if self._mid is not None:
            B -= self._W @ self._mid @ self._W.T
        return B
