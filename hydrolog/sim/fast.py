"""The plant's substep on Python floats: the same arithmetic as :func:`hydrolog.sim.plant.plant_step`
and :func:`hydrolog.sim.plant.rigid_body`, written out per joint.

With four joints, numpy's per-call overhead dominates the substep; scalar float code runs the
same linearly implicit Euler step about three times faster.  tests/sim/test_fast.py checks
that it agrees with the numpy step to rounding (relative 1e-9 after a second of motion).
The equations and their numbers are documented in :mod:`hydrolog.sim.plant`.
"""

from __future__ import annotations

import math

from hydrolog.model.hydraulics import P_LAMINAR

_SQ = math.sqrt(P_LAMINAR)


class FastStepper:
    """Runs substeps of one plant (``PlantParams`` and ``Bodies``) on float lists.

    State lists: q, qd, pa, pb, spool (4 floats each) and ps (float).
    """

    def __init__(self, p, bd):
        L = lambda a: [float(x) for x in a]  # noqa: E731
        self.p = p
        self.kq, self.tau_v, self.stroke = L(p.kq), L(p.tau_v), L(p.stroke)
        self.rot = [bool(x) for x in p.rotary]
        self.phi0, self.ab, self.ab2, self.two_ab = L(p.phi0), L(p.ab), L(p.ab2), L(p.two_ab)
        self.lever, self.l_ret, self.x_rot0 = L(p.lever), L(p.l_retracted), L(p.x_rot0)
        self.Aa, self.Ab, self.Aa2, self.Ab2 = L(p.area_a), L(p.area_b), L(p.area_a2), L(p.area_b2)
        self.dead_a, self.dead_b, self.leakage = L(p.dead_a), L(p.dead_b), L(p.leakage)
        self.Fc_cyl, self.Fs_cyl, self.Fv_cyl = L(p.Fc_cyl), L(p.Fs_cyl), L(p.Fv_cyl)
        self.Fc, self.Fv, self.offset = L(p.Fc), L(p.Fv), L(p.offset)
        self.set_bodies(bd)
        self._alpha_dt = None

    def set_bodies(self, bd) -> None:
        self.A = [[float(x) for x in row] for row in bd.A]
        self.a = [float(x) for x in bd.a]
        self.P = [float(x) for x in bd.P]
        self.E = [float(x) for x in bd.E]
        self.J0 = float(bd.J0)
        self.m = [float(x) for x in bd.m]
        self.r0 = [float(x) for x in bd.r0]
        self.c = [[float(x) for x in row] for row in bd.c]
        self.mc = [[float(x) for x in row] for row in bd.mc]
        self.g = float(bd.g)

    # ------------------------------------------------------------------ rigid body
    def rigid_body(self, q, qd):
        """(M as 1 + 3x3 blocks, h) on floats: J1, Mq (3x3 list), h (4 list)."""
        A, P, E, a, g = self.A, self.P, self.E, self.a, self.g
        f1 = q[1]
        f2 = f1 + q[2]
        f3 = f2 + q[3]
        w1 = qd[1]
        w2 = w1 + qd[2]
        w3 = w2 + qd[3]
        c1, c2, c3 = math.cos(f1), math.cos(f2), math.cos(f3)
        s1, s2, s3 = math.sin(f1), math.sin(f2), math.sin(f3)
        C12 = c1 * c2 + s1 * s2
        C13 = c1 * c3 + s1 * s3
        C23 = c2 * c3 + s2 * s3
        S12 = s1 * c2 - c1 * s2  # sin(phi1 - phi2)
        S13 = s1 * c3 - c1 * s3
        S23 = s2 * c3 - c2 * s3
        m00 = A[0][0] + P[0]
        m11 = A[1][1] + P[1]
        m22 = A[2][2] + P[2]
        m01 = A[0][1] * C12
        m02 = A[0][2] * C13
        m12 = A[1][2] * C23
        # J1 and its derivatives
        J1 = self.J0 + E[0] * s1 * s1 + E[1] * s2 * s2 + E[2] * s3 * s3
        t0 = t1 = t2 = 0.0
        m, r0, cc, mc = self.m, self.r0, self.c, self.mc
        for b in range(5):
            cb = cc[b]
            r = r0[b] + cb[0] * c1 + cb[1] * c2 + cb[2] * c3
            J1 += m[b] * r * r
            mcb = mc[b]
            t0 += mcb[0] * r
            t1 += mcb[1] * r
            t2 += mcb[2] * r
        d0 = -2.0 * s1 * t0 + 2.0 * s1 * c1 * E[0]
        d1 = -2.0 * s2 * t1 + 2.0 * s2 * c2 * E[1]
        d2 = -2.0 * s3 * t2 + 2.0 * s3 * c3 * E[2]
        v0 = qd[0] * qd[0]
        w11, w22, w33 = w1 * w1, w2 * w2, w3 * w3
        # h_phi_i = sum_j A_ij sin(phi_i - phi_j) phid_j^2 - 1/2 dJ1_i qd1^2 + g a_i cos(phi_i)
        h0 = A[0][1] * S12 * w22 + A[0][2] * S13 * w33 - 0.5 * d0 * v0 + g * a[0] * c1
        h1 = -A[1][0] * S12 * w11 + A[1][2] * S23 * w33 - 0.5 * d1 * v0 + g * a[1] * c2
        h2 = -A[2][0] * S13 * w11 - A[2][1] * S23 * w22 - 0.5 * d2 * v0 + g * a[2] * c3
        # T^T X T: (k, l) entry = sum over i >= k, j >= l
        x22 = m22
        x12 = m12 + m22
        x11 = m11 + 2.0 * m12 + m22
        x02 = m02 + m12 + m22
        x01 = (m01 + m02) + (m11 + m12) + (m12 + m22)
        x00 = m00 + m11 + m22 + 2.0 * (m01 + m02 + m12)
        Mq = [[x00, x01, x02], [x01, x11, x12], [x02, x12, x22]]
        h = [(d0 * w1 + d1 * w2 + d2 * w3) * qd[0], h0 + h1 + h2, h1 + h2, h2]
        return J1, Mq, h

    # ------------------------------------------------------------------ substeps
    def run(self, st, u, dt: float, n: int, diag) -> list:
        """Run ``n`` substeps of ``dt`` under the held command ``u`` (4 floats).

        st : [q, qd, pa, pb, spool, ps] (lists of 4 floats, ps a float), updated in place and returned.
        diag : PlantDiagnostics, updated like Plant.step does.
        """
        p = self.p
        q, qd, pa, pb, spool, ps = st
        if self._alpha_dt != dt:
            self._alpha = [1.0 - math.exp(-dt / tv) for tv in self.tau_v]
            self._alpha_dt = dt
        alpha = self._alpha
        db = float(p.deadband)
        pt, beta = float(p.pt), float(p.beta)
        stribeck = p.stribeck
        v_st, v_s = float(p.v_st), float(p.v_s)
        k_stop, c_stop = float(p.k_stop), float(p.c_stop)
        pump, rg, pc = float(p.pump_flow), float(p.relief_gain), float(p.p_crack)
        cline = beta / float(p.line_volume)
        dt2 = dt * dt
        mu = [0.0] * 4
        S = [0.0] * 4
        tau0 = [0.0] * 4
        rng4 = range(4)
        for _ in range(n):
            spool = [spool[i] + alpha[i] * (u[i] - spool[i]) for i in rng4]
            pa_e = [0.0] * 4
            pb_e = [0.0] * 4
            KA = [0.0] * 4
            KB = [0.0] * 4
            diagv = [0.0] * 4
            tau_h = [0.0] * 4
            pen = [0.0] * 4
            touching = False
            draw = 0.0
            g_draw = 0.0
            for i in rng4:
                sp = spool[i]
                if db > 0.0:
                    uf = (sp - db if sp > db else (sp + db if sp < -db else 0.0))
                else:
                    uf = sp
                qi = q[i]
                if self.rot[i]:
                    mui = self.lever[i]
                    x = self.x_rot0[i] + mui * qi
                else:
                    psi = qi + self.phi0[i]
                    lc = math.sqrt(self.ab2[i] - self.two_ab[i] * math.cos(psi))
                    mui = self.ab[i] * math.sin(psi) / lc
                    x = lc - self.l_ret[i]
                mu[i] = mui
                stroke = self.stroke[i]
                xc = 0.0 if x < 0.0 else (stroke if x > stroke else x)
                Va = self.dead_a[i] + self.Aa[i] * xc
                Vb = self.dead_b[i] + self.Ab[i] * (stroke - xc)
                pai, pbi = pa[i], pb[i]
                if uf >= 0.0:
                    dp1, dp2 = ps - pai, pbi - pt
                else:
                    dp1, dp2 = pai - pt, ps - pbi
                a1, a2 = abs(dp1), abs(dp2)
                r1 = math.sqrt(a1 if a1 > P_LAMINAR else P_LAMINAR)
                r2 = math.sqrt(a2 if a2 > P_LAMINAR else P_LAMINAR)
                kqu = self.kq[i] * uf
                Qa = kqu * dp1 / r1
                Qb = kqu * dp2 / r2
                leak = self.leakage[i] * (pai - pbi)
                aku = abs(kqu)
                ga = aku * (0.5 if r1 > _SQ else 1.0) / r1
                gb = aku * (0.5 if r2 > _SQ else 1.0) / r2
                Ka = beta / Va
                Kb = beta / Vb
                Ka = Ka / (1.0 + dt * Ka * ga)
                Kb = Kb / (1.0 + dt * Kb * gb)
                KA[i], KB[i] = Ka, Kb
                pae = pai + dt * Ka * (Qa - leak)
                pbe = pbi + dt * Kb * (leak - Qb)
                pa_e[i], pb_e[i] = pae, pbe
                K = mui * mui * (Ka * self.Aa2[i] + Kb * self.Ab2[i])
                tau_h[i] = mui * (pae * self.Aa[i] - pbe * self.Ab[i])
                # friction secant (see plant.friction_secant)
                if stribeck:
                    v = mui * qd[i]
                    xx = v / v_st
                    th = (1.0 if abs(xx) < 1e-8 else math.tanh(xx) / xx) / v_st
                    fc = self.Fc_cyl[i]
                    level = fc + (self.Fs_cyl[i] - fc) * math.exp(-(v / v_s) ** 2)
                    Si = mui * mui * (level * th + self.Fv_cyl[i])
                    tau0[i] = 0.0
                else:
                    aq = abs(qd[i])
                    Si = self.Fc[i] / (aq if aq > 1.0e-4 else 1.0e-4) + self.Fv[i]
                    tau0[i] = self.offset[i]
                S[i] = Si
                dv = dt * Si + dt2 * K
                pe = (-x if x < 0.0 else 0.0) - (x - stroke if x > stroke else 0.0)
                if pe != 0.0:
                    touching = True
                    dv += dt * mui * mui * (c_stop + dt * k_stop)
                    tau_h[i] += mui * k_stop * pe
                pen[i] = pe
                diagv[i] = dv
                if uf >= 0.0:
                    draw += Qa
                    g_draw += ga
                else:
                    draw -= Qb
                    g_draw += gb
            J1, Mq, h = self.rigid_body(q, qd)
            # rhs = M qd + dt (tau_h + tau_stop - tau0 - h)
            r0 = J1 * qd[0] + dt * (tau_h[0] - tau0[0] - h[0])
            rr = [Mq[k][0] * qd[1] + Mq[k][1] * qd[2] + Mq[k][2] * qd[3]
                  + dt * (tau_h[k + 1] - tau0[k + 1] - h[k + 1]) for k in range(3)]
            a_, b_, c_ = Mq[0][0] + diagv[1], Mq[0][1], Mq[0][2]
            d_, e_, f_ = Mq[1][0], Mq[1][1] + diagv[2], Mq[1][2]
            g_, h_, i_ = Mq[2][0], Mq[2][1], Mq[2][2] + diagv[3]
            r1_, r2_, r3_ = rr
            ei_fh, fg_di, dh_eg = e_ * i_ - f_ * h_, f_ * g_ - d_ * i_, d_ * h_ - e_ * g_
            det = a_ * ei_fh + b_ * fg_di + c_ * dh_eg
            y1 = (r1_ * ei_fh + b_ * (r3_ * f_ - r2_ * i_) + c_ * (r2_ * h_ - r3_ * e_)) / det
            y2 = (a_ * (r2_ * i_ - r3_ * f_) + r1_ * fg_di + c_ * (r3_ * d_ - r2_ * g_)) / det
            y3 = (a_ * (r3_ * e_ - r2_ * h_) + b_ * (r2_ * g_ - r3_ * d_) + r1_ * dh_eg) / det
            qd = [r0 / (J1 + diagv[0]), y1, y2, y3]
            q = [q[i] + dt * qd[i] for i in rng4]
            pa = [0.0] * 4
            pb = [0.0] * 4
            for i in rng4:
                xdot = mu[i] * qd[i]
                va = pa_e[i] - dt * KA[i] * self.Aa[i] * xdot
                vb = pb_e[i] + dt * KB[i] * self.Ab[i] * xdot
                pa[i] = va if va > 0.0 else 0.0
                pb[i] = vb if vb > 0.0 else 0.0
            num = ps + dt * cline * (pump - draw + g_draw * ps)
            den = 1.0 + dt * cline * g_draw
            ps_new = num / den
            if ps_new > pc:
                ps_new = (num + dt * cline * rg * pc) / (den + dt * cline * rg)
            ps = ps_new if ps_new > 0.0 else 0.0
            # diagnostics (as Plant.step)
            if draw > diag.max_draw:
                diag.max_draw = draw
            if draw > pump:
                diag.over_demand_time += dt
            if ps < diag.min_ps:
                diag.min_ps = ps
            if ps > diag.max_ps:
                diag.max_ps = ps
            if ps < pc:
                diag.pump_limited_time += dt
            if touching:
                for i in rng4:
                    if pen[i] != 0.0:
                        diag.end_stop_time[i] += dt
                        ap = abs(pen[i])
                        if ap > diag.max_penetration[i]:
                            diag.max_penetration[i] = ap
        st[:] = [q, qd, pa, pb, spool, ps]
        return st
