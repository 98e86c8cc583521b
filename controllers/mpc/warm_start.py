"""The MPC's warm start: the previous plan read one control period later, as the decision
vector of the next solve (the control period is a fraction of a stage)."""

from __future__ import annotations

import numpy as np

from decentral.controllers.mpc.ocp import MultipleShootingOCP


def resample(values: np.ndarray, fraction: float) -> np.ndarray:
    """Rows of a stage trajectory read ``fraction`` stages later (linear, last row held):
    ``np.interp`` per column (the reference :class:`Shift` reproduces bit for bit)."""
    grid = np.arange(len(values), dtype=float)
    where = np.minimum(grid + fraction, grid[-1])
    return np.column_stack([np.interp(where, grid, values[:, i]) for i in range(values.shape[1])])


class Shift:
    """The warm start of ``RecedingHorizonMPC._shift`` from a plan, as a few vectorised
    index operations on the decision vector: per row ``k`` read at ``t = min(k + f, last)``,
    ``v[j] + (v[j + 1] - v[j]) (t - j)`` with ``j = floor(t)`` -- ``np.interp``'s formula
    (its slope's division by the grid step 1.0 is exact), so the same numbers."""

    def __init__(self, ocp: MultipleShootingOCP, nx: int, fraction: float) -> None:
        n, nz, nu, stride = ocp.N, ocp.nz, ocp.nu, ocp.nz + ocp.nu
        rate = np.asarray(ocp.rate_index, dtype=int)
        starts = np.arange(n + 1) * stride
        x_pos = starts[:, None] + np.arange(nx)
        u_pos = starts[:-1, None] + nz + np.arange(nu)
        self.fraction = fraction
        self.x_j, self.x_j1, self.x_t, self.x_last = self._rows(x_pos, fraction)
        self.u_j, self.u_j1, self.u_t, self.u_last = self._rows(u_pos, fraction)
        self.x_pos, self.u_pos = x_pos, u_pos
        self.p_pos = starts[:, None] + nx + np.arange(len(rate))
        self.rate, self.nz, self.nw = rate, nz, ocp.nw

    @staticmethod
    def _rows(pos: np.ndarray, fraction: float):
        n = len(pos)
        grid = np.arange(n, dtype=float)
        where = np.minimum(grid + fraction, grid[-1])
        j = np.minimum(np.floor(where).astype(int), max(n - 2, 0))
        j1 = np.minimum(j + 1, n - 1)
        last = where == grid[-1]
        return pos[j], pos[j1], (where - grid[j])[:, None], (last, pos[-1])

    def _read(self, plan, j, j1, t, last) -> np.ndarray:
        low = plan[j]
        out = (plan[j1] - low) * t + low
        out[last[0]] = plan[last[1]]
        return out

    def __call__(self, plan, u_last, lo, hi, lbw, ubw) -> np.ndarray:
        x = self._read(plan, self.x_j, self.x_j1, self.x_t, self.x_last)
        u = np.clip(self._read(plan, self.u_j, self.u_j1, self.u_t, self.u_last), lo, hi)
        w = np.empty(self.nw)
        w[self.x_pos] = x
        w[self.u_pos] = u
        w[self.p_pos[0]] = u_last[self.rate]
        w[self.p_pos[1:]] = u[:, self.rate]
        nz = self.nz
        np.clip(w[nz:], lbw[nz:], ubw[nz:], out=w[nz:])
        return w


__all__ = ["Shift", "resample"]
