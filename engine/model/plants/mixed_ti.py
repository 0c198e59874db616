"""The mixed swarm's Taichi form (the engine's), beside its numpy form in `mixed`.

Agent i's plant is θ_i[0] = k (an exact small integer as a real); its own row follows. The
kinematics ``kin`` is every plant's kinematics side by side (q alone does not say which
plant an agent has, so each agent pays for every plant's sines and cosines); M is carried
as a dense m × m matrix (each plant's ``dense``) and solved by Cholesky; everything else
is only agent i's plant's, in one branch per plant unrolled at compile time.
"""

import taichi as ti

from .dense_ti import DenseForm
from .mixed import PLANT_COLUMN


@ti.data_oriented
class MixedForm(DenseForm):
    """``forms[k]`` the Taichi form of plant k, ``widths[k]`` its parameter row's width; M
    dense, M u and M⁻¹ v those of `DenseForm`."""

    def __init__(self, joints: int, forms: tuple, widths: tuple[int, ...]) -> None:
        super().__init__(joints)
        self.forms = forms
        self.widths = widths
        self.kin_at = [sum(f.kin_width for f in forms[:k]) for k in range(len(forms))]
        self.kin_width = sum(f.kin_width for f in forms)

    @ti.func
    def _row(self, th, k: ti.template()):
        """Plant k's own parameter row from agent i's θ_i."""
        return ti.Vector([th[1 + c] for c in ti.static(range(self.widths[k]))])

    @ti.func
    def _kin(self, kin, k: ti.template()):
        """Plant k's kinematics out of the side-by-side vector."""
        return ti.Vector([kin[self.kin_at[k] + c]
                          for c in ti.static(range(self.forms[k].kin_width))])

    @ti.func
    def kinematics(self, qq):
        out = ti.Vector([0.0] * self.kin_width)
        for k in ti.static(range(len(self.forms))):
            part = self.forms[k].kinematics(qq)
            for c in ti.static(range(self.forms[k].kin_width)):
                out[self.kin_at[k] + c] = part[c]
        return out

    @ti.func
    def kinematics_near(self, base, q0, qq):
        out = base
        for k in ti.static(range(len(self.forms))):
            part = self.forms[k].kinematics_near(self._kin(base, k), q0, qq)
            for c in ti.static(range(self.forms[k].kin_width)):
                out[self.kin_at[k] + c] = part[c]
        return out

    @ti.func
    def inertia(self, th, kin):
        out = ti.Matrix.zero(float, self.joints, self.joints)
        for k in ti.static(range(len(self.forms))):
            if th[PLANT_COLUMN] == k:
                out = self.forms[k].dense(self.forms[k].inertia(self._row(th, k),
                                                                self._kin(kin, k)))
        return out

    @ti.func
    def dynamics(self, th, kin, w, dist, grav, gdir):
        mass = ti.Matrix.zero(float, self.joints, self.joints)
        load = ti.Vector([0.0] * self.joints)
        for k in ti.static(range(len(self.forms))):
            if th[PLANT_COLUMN] == k:
                part, load_k = self.forms[k].dynamics(self._row(th, k), self._kin(kin, k), w,
                                                      dist, grav, gdir)
                mass = self.forms[k].dense(part)
                load = load_k
        return mass, load

    @ti.func
    def net_load(self, th, kin, w, dist, grav, gdir):
        out = ti.Vector([0.0] * self.joints)
        for k in ti.static(range(len(self.forms))):
            if th[PLANT_COLUMN] == k:
                out = self.forms[k].net_load(self._row(th, k), self._kin(kin, k), w, dist,
                                             grav, gdir)
        return out

    @ti.func
    def coriolis(self, th, kin, w):
        out = ti.Vector([0.0] * self.joints)
        for k in ti.static(range(len(self.forms))):
            if th[PLANT_COLUMN] == k:
                out = self.forms[k].coriolis(self._row(th, k), self._kin(kin, k), w)
        return out

    @ti.func
    def gravity(self, th, kin, grav, gdir):
        out = ti.Vector([0.0] * self.joints)
        for k in ti.static(range(len(self.forms))):
            if th[PLANT_COLUMN] == k:
                out = self.forms[k].gravity(self._row(th, k), self._kin(kin, k), grav, gdir)
        return out
