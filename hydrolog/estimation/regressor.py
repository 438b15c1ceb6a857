"""Unfiltered ingredients of the filtered regressor (eq. 7, 30-32), vectorised over samples.

The filter of eq. 31 is applied to the regressor without any raw acceleration by the
standard trick of the adaptive-control literature (Slotine and Li; Middleton and Goodwin):
for body b with unit-mass kinetic energy ``T_b(q, qd) = 1/2 qd^T M_b(q) qd``,

    M_b qdd + C_b qd = d/dt(M_b qd) - C_b^T qd,      C_b^T qd = dT_b/dq,

(because Mdot_b = C_b + C_b^T), so the body's column of eq. 7 is

    Y_b = d/dt[p_b] - k_b + G_b,    p_b = dT_b/dqd = M_b qd,    k_b = dT_b/dq.

``p_b``, ``k_b`` and ``G_b`` come from the dynamics kernel
(:meth:`hydrolog.model.kernel.Kernel.momenta`, docs/kernel.md), elementwise over a leading
sample axis; the estimator takes ``p_b`` and ``G_b - k_b`` from the kernel's compiled loop
(:meth:`~hydrolog.model.kernel.Kernel.momentum_and_force`, checked against ``momenta``).
"""

from __future__ import annotations


class BodyTerms:
    """Unit-mass momenta, energy gradients and gravity columns of every body.

    Parameters
    ----------
    arm : hydrolog.model.dynamics.Arm (its public ``kernel``)
    """

    def __init__(self, arm):
        self.kernel = arm.kernel

    def compute(self, q, qd):
        """p_b = M_b qd, k_b = C_b^T qd = dT_b/dq and G_b for every body.

        Parameters
        ----------
        q, qd : ndarray, shape (N, 4), rad and rad/s

        Returns
        -------
        p : ndarray, shape (N, 5, 4), kg m^2/s per kg (generalised momentum per unit mass)
        k : ndarray, shape (N, 5, 4), N m per kg
        G : ndarray, shape (N, 5, 4), N m per kg (gravity column of eq. 3)
        """
        return self.kernel.momenta(q, qd)

    def parts(self, q, qd, p=None, f=None):
        """p_b and f_b = G_b - k_b, shape (N, 20) each (entry 4 b + i), into ``p``, ``f`` if
        given (views allowed): :meth:`hydrolog.model.kernel.Kernel.momentum_and_force`."""
        return self.kernel.momentum_and_force(q, qd, p, f)
