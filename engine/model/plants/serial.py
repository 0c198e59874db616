"""Serial revolute chains of m = 2…6 joints, planar or spatial, from a link table (numpy).

Parameter row θ_i: `LINK` = 16 numbers per link k = 1..m, in the frame of link k at
q_k = 0 (frames are not rotated at q = 0):

====== ===== ===========================================================================
column width meaning
====== ===== ===========================================================================
axis   3     joint k's axis (normalised on use; spread by no band)
offset 3     joint k's origin in the frame of link k − 1 (the base for k = 1) (m)
mass   1     link mass (kg)
com    3     link centre of mass in its own frame (m)
inertia 6    rotational inertia about the centre of mass, (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
             (kg·m²)
====== ===== ===========================================================================

Kinematics: R_0 = I, p_0 = 0; p_k = p_{k−1} + R_{k−1} offset_k, R_k = R_{k−1} Rot(axis_k,
q_k). Gravity g · ``gravity_direction`` in the base frame. M by the composite-rigid-body
algorithm and C q̇ + G by recursive Newton–Euler (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, ch. 5–6), both in spatial vectors (angular first) at the base origin,
vectorised over agents. Checked against Pinocchio in tests/test_plants.py.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...errors import ScenarioError
from .base import Plant, width_error

#: Numbers per link in a parameter row (module docstring), and the offsets of its columns.
LINK = 16
AXIS, OFFSET, MASS, COM, INERTIA = 0, 3, 6, 7, 10
#: Joint counts a serial chain may have.
MIN_JOINTS, MAX_JOINTS = 2, 6


def link_row(axis, offset, mass, com, inertia) -> tuple[float, ...]:
    """One link's 16 numbers in the order of the module docstring's table."""
    out = (*map(float, axis), *map(float, offset), float(mass), *map(float, com),
           *map(float, inertia))
    if len(out) != LINK:
        raise ValueError(f"a link has {LINK} numbers, got {len(out)}")
    return out


def planar_two_link_row(theta: tuple[float, ...] | np.ndarray) -> tuple[float, ...]:
    """A planar serial chain (axes z, links along x, gravity −y) with the dynamics of the
    two-link parameters θ = (a1, …, a5) of docs/model.md §3.1.

    With link lengths l1, centres lc1, lc2 and inertias I1, I2 about z: a1 = m1 lc1² + m2 l1²
    + I1, a2 = m2 lc2² + I2, a3 = m2 l1 lc2, a4 = m1 lc1 + m2 l1, a5 = m2 lc2. Five equations
    for seven unknowns: the masses are chosen so that each link's inertia is half its
    a-term, m2 = 2 a5²/a2 (I2 = a2/2) and m1 = 2 (a4 − m2 l1)²/(a1 − m2 l1²)
    (I1 = (a1 − m2 l1²)/2). `ValueError` where no such chain exists.
    """
    a1, a2, a3, a4, a5 = (float(x) for x in theta)
    m2 = 2.0 * a5**2 / a2
    lc2 = a5 / m2
    l1 = a3 / a5
    rest = a1 - m2 * l1**2
    if not (rest > 0 and a4 - m2 * l1 > 0):
        raise ValueError(f"no planar chain has θ = {tuple(theta)}")
    m1 = 2.0 * (a4 - m2 * l1) ** 2 / rest
    lc1 = (a4 - m2 * l1) / m1
    i1, i2 = rest / 2.0, a2 / 2.0
    z = (0.0, 0.0, 1.0)
    return (link_row(z, (0, 0, 0), m1, (lc1, 0, 0), (i1, i1, i1, 0, 0, 0))
            + link_row(z, (l1, 0, 0), m2, (lc2, 0, 0), (i2, i2, i2, 0, 0, 0)))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of [n, 3] vectors, componentwise (np.cross's arithmetic without its axis
    bookkeeping, which cost the reference most of a serial plant's time at small n)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out = np.empty(a.shape)
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """[…, 3, 3] cross-product matrices [v]× of v [..., 3]."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotation(kx: np.ndarray, kx2: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: [n, 3, 3] rotations by ``angle`` [n] about a unit axis, given its [axis]×
    ``kx`` and ``kx2`` = [axis]×² [n, 3, 3] (they do not change with the angle)."""
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * kx + (1.0 - c) * kx2


def inertia_matrix(six: np.ndarray) -> np.ndarray:
    """[n, 3, 3] symmetric inertia from (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) [n, 6]."""
    out = np.empty((six.shape[0], 3, 3))
    for k, (r, c) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        out[:, r, c] = out[:, c, r] = six[:, k]
    return out


def motion_cross(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """v ×ₘ w of spatial motion vectors [n, 6] (angular first)."""
    out = np.empty(v.shape)
    out[:, :3] = cross(v[:, :3], w[:, :3])
    out[:, 3:] = cross(v[:, :3], w[:, 3:]) + cross(v[:, 3:], w[:, :3])
    return out


def force_cross(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """v ×* f of a spatial motion vector and a spatial force [n, 6] (moment first)."""
    out = np.empty(v.shape)
    out[:, :3] = cross(v[:, :3], f[:, :3]) + cross(v[:, 3:], f[:, 3:])
    out[:, 3:] = cross(v[:, :3], f[:, 3:])
    return out


class Serial(Plant):
    """A revolute chain from a link table (module docstring)."""

    name: ClassVar[str] = "serial"
    taichi_form: ClassVar[str] = "engine.model.plants.serial_ti:SerialForm"

    @classmethod
    def joints_of(cls, width: int, key: str) -> int:
        m, rest = divmod(width, LINK)
        if rest or not MIN_JOINTS <= m <= MAX_JOINTS:
            raise width_error(key, width, f"serial takes {LINK} numbers per link (axis 3, "
                              f"offset 3, mass, com 3, inertia 6) for {MIN_JOINTS}..{MAX_JOINTS} "
                              "links")
        return m

    @property
    def params(self) -> int:
        return LINK * self.joints

    def banded(self) -> np.ndarray:
        keep = np.ones(self.params, dtype=bool)
        for k in range(self.joints):
            keep[k * LINK + AXIS : k * LINK + AXIS + 3] = False
        return keep

    def check_params(self, theta: np.ndarray, key: str, sets: int) -> None:
        for k in range(self.joints):
            cols = theta[:, k * LINK : (k + 1) * LINK]
            axis_ok = np.linalg.norm(cols[:, AXIS : AXIS + 3], axis=1) > 1e-12
            eig = np.linalg.eigvalsh(inertia_matrix(cols[:, INERTIA:]))
            # a rigid body's principal moments obey the triangle inequality
            tri = eig.sum(1)[:, None] - 2.0 * eig
            bad = ~axis_ok | ~(cols[:, MASS] > 0) | ~(eig[:, 0] >= 0) | ~(tri.min(1) >= -1e-12
                                                                         * eig[:, 2])
            if np.any(bad):
                a = int(np.argmax(bad))
                raise ScenarioError(f"{key}[{a % sets}]", f"<link {k}: {cols[a].tolist()}>",
                                    "each link needs a nonzero axis, mass > 0 and a physical "
                                    "inertia (positive semidefinite, principal moments obeying "
                                    "the triangle inequality)")

    # -------------------------------------------------------------- kept answers

    #: Answers kept per plant object: one right-hand side asks for the bodies, M, C q̇ and G
    #: of the true θ and M̂ of the nominal θ̂ (the same values when θ̂ = θ), all at one q.
    KEPT = 8

    def _kept(self, kind: tuple, theta: np.ndarray, q: np.ndarray, make):
        """``make()``, or the answer kept for ``kind`` at the same θ and q values (compared,
        not trusted by identity: θ and θ̂ are two arrays, and either may change in place)."""
        memo = self.__dict__.setdefault("_memo", [])
        for key, th, qq, value in memo:
            if (key == kind and th.shape == theta.shape and qq.shape == q.shape
                    and np.array_equal(qq, q) and np.array_equal(th, theta)):
                return value
        value = make()
        memo.insert(0, (kind, theta.copy(), q.copy(), value))
        del memo[self.KEPT:]
        return value

    # -------------------------------------------------------------- kinematics

    def _links(self, theta: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """Per link the parts of θ that do not depend on q: the unit axis, [axis]× and its
        square (Rodrigues' terms), the offset, mass, centre of mass and the inertia matrix."""
        def make():
            out = []
            for k in range(self.joints):
                c = theta[:, k * LINK : (k + 1) * LINK]
                axis = c[:, AXIS : AXIS + 3] / np.linalg.norm(c[:, AXIS : AXIS + 3],
                                                              axis=1)[:, None]
                kx = skew(axis)
                out.append((axis, kx, kx @ kx, c[:, OFFSET : OFFSET + 3], c[:, MASS],
                            c[:, COM : COM + 3], inertia_matrix(c[:, INERTIA:])))
            return out
        return self._kept(("links",), theta, _NO_Q, make)

    def _bodies(self, q: np.ndarray, theta: np.ndarray):
        """Per link k: the motion subspace S_k [n, 6] and the spatial inertia I_k [n, 6, 6],
        both at the base origin."""
        return self._kept(("bodies",), theta, q, lambda: self._compute_bodies(q, theta))

    def _compute_bodies(self, q: np.ndarray, theta: np.ndarray):
        n = q.shape[0]
        rot, pos = np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        subspace, inertia = [], []
        for k, (axis, kx, kx2, offset, mass, com, i_com) in enumerate(self._links(theta)):
            pos = pos + np.einsum("nij,nj->ni", rot, offset)
            z = np.einsum("nij,nj->ni", rot, axis)  # the axis in the base frame
            rot = rot @ rotation(kx, kx2, q[:, k])
            c = pos + np.einsum("nij,nj->ni", rot, com)
            ic = rot @ i_com @ np.swapaxes(rot, 1, 2)
            cx = skew(c)
            spatial = np.zeros((n, 6, 6))
            spatial[:, :3, :3] = ic - mass[:, None, None] * (cx @ cx)
            spatial[:, :3, 3:] = mass[:, None, None] * cx
            spatial[:, 3:, :3] = -mass[:, None, None] * cx
            spatial[:, 3:, 3:] = mass[:, None, None] * np.eye(3)
            subspace.append(np.concatenate([z, cross(pos, z)], 1))
            inertia.append(spatial)
        return subspace, inertia

    # -------------------------------------------------------------- dynamics

    def inertia(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """CRBA: M_ij = S_iᵀ I^c_max(i,j) S_j with the composite inertias I^c_k = Σ_{j≥k} I_j."""
        return self._kept(("inertia",), theta, q, lambda: self._crba(q, theta))

    def _crba(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        subspace, inertia = self._bodies(q, theta)
        m = self.joints
        out = np.zeros((q.shape[0], m, m))
        composite = np.zeros_like(inertia[0])
        for k in reversed(range(m)):
            composite = composite + inertia[k]
            force = np.einsum("nij,nj->ni", composite, subspace[k])  # I^c_k S_k
            for j in range(k + 1):
                out[:, j, k] = out[:, k, j] = np.einsum("ni,ni->n", subspace[j], force)
        return out

    def _rnea(self, q: np.ndarray, dq: np.ndarray | None, theta: np.ndarray, g: float
              ) -> tuple[np.ndarray | None, np.ndarray]:
        """RNEA at q̈ = 0, the base accelerating at −g⃗ (gravity as a fiction), with the
        velocity terms and the gravity terms summed apart: (C q̇, G), C q̇ None without
        ``dq``. Each is bit for bit what a pass with the other term zero gives."""
        subspace, inertia = self._bodies(q, theta)
        n = q.shape[0]
        fall = np.zeros((n, 6))
        fall[:, 3:] = -g * self.gravity_direction
        vel = np.zeros((n, 6))
        acc = np.zeros((n, 6))
        moving, weight = [], []
        for k in range(self.joints):
            weight.append(np.einsum("nij,nj->ni", inertia[k], fall))
            if dq is None:
                continue
            vj = subspace[k] * dq[:, k, None]
            vel = vel + vj
            acc = acc + motion_cross(vel, vj)
            iv = np.einsum("nij,nj->ni", inertia[k], vel)
            moving.append(np.einsum("nij,nj->ni", inertia[k], acc) + force_cross(vel, iv))
        return (None if dq is None else self._project(subspace, moving),
                self._project(subspace, weight))

    def _project(self, subspace: list[np.ndarray], forces: list[np.ndarray]) -> np.ndarray:
        """τ_k = S_kᵀ Σ_{j≥k} f_j [n, m]: the joint torques of the link forces f_j [n, 6]."""
        out = np.zeros((forces[0].shape[0], self.joints))
        total = np.zeros_like(forces[0])
        for k in reversed(range(self.joints)):
            total = total + forces[k]
            out[:, k] = np.einsum("ni,ni->n", subspace[k], total)
        return out

    def coriolis(self, q: np.ndarray, dq: np.ndarray, theta: np.ndarray) -> np.ndarray:
        # one sweep gives G too: kept for the gravity call that follows at this q (and g)
        cdq, weight = self._rnea(q, dq, theta, 1.0)
        self._kept(("gravity per g",), theta, q, lambda: weight)
        return cdq

    def gravity(self, q: np.ndarray, theta: np.ndarray, g: float) -> np.ndarray:
        """G(q) = g · G₁(q), G₁ the gravity terms of a unit g (kept per θ and q)."""
        per_g = self._kept(("gravity per g",), theta, q, lambda: self._rnea(q, None, theta,
                                                                          1.0)[1])
        return g * per_g


#: The q of a kept answer that does not depend on q (`Serial._links`).
_NO_Q = np.zeros(0)
