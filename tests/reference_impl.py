"""An independent, vectorised (numpy) implementation of one controller step,
written directly from SPEC section 4 and the paper's equations, to test
:class:`auvctl.controller.Controller` against. It shares no code with the
package: rotations come from scipy, channels are numpy arrays.
"""
import numpy as np
from scipy.spatial.transform import Rotation

CH = ("u", "q", "r")


def sgn(x):
    return np.sign(x)


class ReferenceController:
    def __init__(self, p):
        self.p = p
        m = p.method
        pre = {1: "BSMC", 2: "BDSC_ESO", 3: "NTSMC", 4: "Proposed"}[m]
        g = lambda name: np.array([getattr(p, f"{pre}_{name}_{c}") for c in CH])
        self.k1, self.k2 = g("k1"), g("k2")
        if m in (3, 4):
            self.kv = g("k_v")
            self.pp, self.qq = getattr(p, pre + "_p"), getattr(p, pre + "_q")
        if m in (2, 4):
            self.l1, self.l2 = g("lambda1"), g("lambda2")
        self.T = np.array([p.T_u, p.T_q, p.T_r])
        self.M = np.array([p.m1, p.m4, p.m5])
        self.lim = np.array([p.X_max, p.M_max, p.N_max])
        self.k = 0

    def drift(self, u, v, w, q, r, theta):
        p = self.p
        # eq. (3) without control and disturbance, actuated rows only
        du = p.m2 / p.m1 * v * r - p.m3 / p.m1 * w * q - p.d1 / p.m1 * u
        dq = -(p.m1 - p.m3) / p.m4 * u * w - p.d4 / p.m4 * q - p.W_GML * np.sin(theta) / p.m4
        dr = (p.m1 - p.m2) / p.m5 * u * v - p.d5 / p.m5 * r
        return np.array([du, dq, dr])

    def step(self, meas, ref, h):
        p = self.p
        x, y, z, th, ps, u, v, w, q, r = meas
        P = np.array([x, y, z])
        Pr, Vr, Ar = np.array(ref[:3]), np.array(ref[3:6]), np.array(ref[6:9])
        vp = np.linalg.norm(Vr)
        hor = np.hypot(Vr[0], Vr[1])
        th_r = -np.arctan(Vr[2] / hor)
        ps_r = np.arctan2(Vr[1], Vr[0])
        # time derivatives of theta_r and psi_r by the chain rule
        dhor = (Vr[0] * Ar[0] + Vr[1] * Ar[1]) / hor
        dth_r = -(Ar[2] * hor - Vr[2] * dhor) / (hor ** 2 + Vr[2] ** 2)
        dps_r = (Vr[0] * Ar[1] - Vr[1] * Ar[0]) / hor ** 2
        # R1 = earth-to-body rotation = (Rz(psi) Ry(theta))^T
        R1 = Rotation.from_euler("ZY", [ps, th]).as_matrix().T
        xe, ye, ze = R1 @ (P - Pr)
        the = th - th_r
        pse = np.angle(np.exp(1j * (ps - ps_r)))
        yaw_term = dps_r / np.cos(th_r) if p.yaw_reference_term == 2 else dps_r
        o = p.o
        ud = (-p.k_x * xe + vp * np.sin(th_r) * np.sin(th) + vp * np.cos(th_r) * np.cos(th) * np.cos(pse)
              - p.k_y * abs(ye) * sgn(xe) / (o + abs(xe)))
        qd = (-p.k_theta * np.sin(the) + dth_r + vp * ze * np.cos(pse)
              - p.k_z * abs(ze) * sgn(np.sin(the)) / (o + abs(np.sin(the))))
        rd = (-p.k_psi * np.sin(pse) + yaw_term - vp * ye * np.cos(th_r)) * np.cos(th)
        vd = np.array([ud, qd, rd])
        nu = np.array([u, q, r])
        f = self.drift(u, v, w, q, r, th)
        m = p.method
        first = self.k == 0
        est = np.zeros(3)
        if m == 4:
            if first:
                self.nh, self.D = nu.copy(), np.zeros(3)
            elif p.sto_discretization == 2:
                wv = self.nh + self.hp * (self.fp + self.tp / self.M + self.D) - nu
                b = self.hp ** 2 * self.l2
                inside = np.abs(wv) <= b
                s_ = np.where(inside, wv / b, np.sign(wv))
                yy = (-self.hp * self.l1 + np.sqrt((self.hp * self.l1) ** 2 + 4 * np.maximum(np.abs(wv) - b, 0))) / 2
                e = np.where(inside, 0.0, s_ * yy ** 2)
                self.D = self.D - self.hp * self.l2 * s_
                self.nh = nu + e
            est = self.D
        if m == 2:
            if first:
                self.z1, self.z2 = nu.copy(), np.zeros(3)
            est = self.z2
        if m == 1:
            vref = vd
            vref_dot = np.zeros(3) if first else (vd - self.vdp) / self.hp
        else:
            if first:
                self.vdf = vd.copy()
            vref = self.vdf
            vref_dot = (vd - self.vdf) / self.T
        ve = nu - vref
        if m in (1, 2):
            s = ve
            a = -self.k1 * s - self.k2 * sgn(s) + vref_dot - (est if m == 2 else 0)
        else:
            s = ve + self.kv * np.abs(ve) ** self.pp * sgn(ve)
            num = -self.k1 * s - self.k2 * np.abs(s) ** self.qq * sgn(s)
            with np.errstate(divide="ignore"):
                den = 1 + self.kv * self.pp * np.abs(ve) ** (self.pp - 1)
            frac = np.where(ve == 0, 0.0, num / den)
            a = frac + vref_dot - (est if m == 4 else 0)
        tau = self.M * (a - f)
        tau = np.where(self.lim > 0, np.clip(tau, -self.lim, self.lim), tau)
        out = np.concatenate([tau, self.M * est, vd, vref, [xe, ye, ze, the, pse], s])
        # advance
        if m == 1:
            self.vdp = vd
        else:
            self.vdf = vd + (self.vdf - vd) * np.exp(-h / self.T)
        if m == 2:
            e = self.z1 - nu
            self.z1, self.z2 = self.z1 + h * (f + self.z2 + tau / self.M - self.l1 * e), self.z2 - h * self.l2 * e
        if m == 4 and p.sto_discretization == 1:
            e = self.nh - nu
            self.nh = self.nh + h * (f + tau / self.M + self.D - self.l1 * np.sqrt(np.abs(e)) * sgn(e))
            self.D = self.D - h * self.l2 * sgn(e)
        self.fp, self.tp, self.hp = f, tau, h
        self.k += 1
        return out
