"""Dense m × m mass matrices in Taichi form: M u and M⁻¹ v by Cholesky (M = L Lᵀ).

The base of the plant forms that carry M as a dense matrix: the serial chain (no closed
form) and a mixed swarm (`mixed_ti`, each plant's M made dense). Unrolled at compile time
over m.
"""

import taichi as ti


@ti.data_oriented
class DenseForm:
    """Products and solves with a symmetric positive definite ``joints`` × ``joints`` M."""

    def __init__(self, joints: int) -> None:
        self.joints = joints

    @ti.func
    def dense(self, mm):
        """M as an m × m matrix: already one."""
        return mm

    @ti.func
    def times(self, mm, u):
        """M u."""
        return mm @ u

    @ti.func
    def solve(self, mm, v):
        """M⁻¹ v: L by Cholesky, then forward and back substitution."""
        m = ti.static(self.joints)
        low = ti.Matrix.zero(float, m, m)
        for j in ti.static(range(m)):
            diag = mm[j, j]
            for k in ti.static(range(j)):
                diag = diag - low[j, k] * low[j, k]
            low[j, j] = ti.sqrt(diag)
            for i in ti.static(range(j + 1, m)):
                v_ij = mm[i, j]
                for k in ti.static(range(j)):
                    v_ij = v_ij - low[i, k] * low[j, k]
                low[i, j] = v_ij / low[j, j]
        y = ti.Vector([0.0] * m)
        for i in ti.static(range(m)):
            acc = v[i]
            for k in ti.static(range(i)):
                acc = acc - low[i, k] * y[k]
            y[i] = acc / low[i, i]
        x = ti.Vector([0.0] * m)
        for ii in ti.static(range(m)):
            i = ti.static(m - 1 - ii)
            acc = y[i]
            for k in ti.static(range(i + 1, m)):
                acc = acc - low[k, i] * x[k]
            x[i] = acc / low[i, i]
        return x
