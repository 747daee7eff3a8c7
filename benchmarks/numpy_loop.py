"""Baseline: the same closed-loop scheme as linkedftc.loop.closed_loop, one Python step at a time.

Every step calls the generated CasADi functions numerically and does the switching, the
laws (52), the filters (59) and RK4 in NumPy.  It exists to measure what the compiled loop
buys, and, being written independently of the SX composition, to check it: the tests
require both to give the same trajectory.
"""

from __future__ import annotations

import numpy as np

from linkedftc.loop.monitors import MONITORS
from linkedftc.loop.reference import reference_function
from linkedftc.model.generated import load_model
from linkedftc.scenarios.loop_inputs import initial_state, input_stream, loop_structure, pack_parameters


class NumpyLoop:
    backend = "NumPy per-step baseline"

    def __init__(self, sc):
        self.sc, self.st = sc, loop_structure(sc)
        m = load_model(sc.model)
        self.f = {k: m[k] for k in ("S", "eta_dot", "M1bar", "M2bar", "Ebar", "Bbar", "z", "eta_c",
                                    "eta_c_dot", "T_alpha")}
        self.ref = reference_function(sc.reference.kind)
        self.mon = MONITORS[sc.monitor.name]

    def call(self, name, *args):
        return np.asarray(self.f[name](*args), dtype=float).reshape(-1, order="F")

    def mat(self, name, *args):
        return np.asarray(self.f[name](*args), dtype=float)

    def filter_terms(self, q, e, p):
        M1inv = np.linalg.inv(self.mat("M1bar", q, p))
        F0 = -M1inv @ (self.mat("M2bar", q, e, p) @ e + self.call("Ebar", q, e, p))
        return F0, M1inv @ self.mat("Bbar", q, p)

    def run_steps(self, n: int):
        """Simulate n steps; returns the array of logged states [t, q, eta] per step."""
        sc, st, N = self.sc, self.st, self.st.n_laws
        L, XL, ns = st.p_layout, st.x_layout, self.mon.n_states
        P = pack_parameters(sc, st)
        p, k = P[L["p"]], P[L["k"]]
        gamma, T_min, dt = P[L["gamma"]][0], P[L["T_min"]][0], P[L["dt"]][0]
        Pmon, (hf, hm) = P[L["monitor"]], P[L["hysteresis"]]
        sig = [np.array(s, dtype=float) for s in st.bank]
        U = input_stream(sc).next(0, n)
        X = initial_state(sc, st, U[0, :6])
        rows = np.empty((n, 7))
        for i in range(n):
            t = i * dt
            q, eta = X[XL["q"]], X[XL["eta"]]
            hats = X[XL["eta_hat"]].reshape(N, 2)
            mus = X[XL["mu"]].reshape(N, ns)
            active, since = int(X[XL["active"]][0]), X[XL["since"]][0]
            nq, ne = (U[i, 0:4], U[i, 4:6]) if st.noisy else (np.zeros(4), np.zeros(2))
            sig_true = U[i, 6:10]
            ref = np.asarray(self.ref(t, P[L["ref"]]), dtype=float).ravel()
            qm, em = q + nq, eta + ne
            J = np.array([float(self.mon.cost(np.sum((em - hats[j]) ** 2), mus[j], Pmon)) for j in range(N)])
            best = int(np.argmin(J))
            switch = since + 0.5 * dt >= T_min and best != active and J[best] * (1 + hf) + hm < J[active]
            if switch:
                active = best
            z = self.call("z", qm, ref, p)
            f_eta = np.array([z[0] + z[2] * (z[3] + ref[4] / ref[3] * (1 + z[2] ** 2)), z[3] / k[1]])
            eta_c = self.call("eta_c", qm, ref, k[:3], p)
            eta_c_dot = self.call("eta_c_dot", qm, em, ref, k[:3], p)
            T_alpha = self.mat("T_alpha", qm, ref, p)
            F0, G = self.filter_terms(qm, em, p)
            v = -k[3] * (em - eta_c) - T_alpha.T @ f_eta - F0 + eta_c_dot
            Gk = G * sig[active]
            u = Gk.T @ np.linalg.solve(Gk @ Gk.T, v)
            tau = sig_true * u
            rows[i] = (t, *q, *eta)

            def rhs(Z, nq=nq, ne=ne, u=u, tau=tau):
                qq, ee = Z[0:4], Z[4:6]
                hh = Z[6:6 + 2 * N].reshape(N, 2)
                mm = Z[6 + 2 * N:].reshape(N, ns)
                qs, es = qq + nq, ee + ne
                F0s, Gs = self.filter_terms(qs, es, p)
                d_hat = [-gamma * (hh[j] - es) + F0s + Gs @ (sig[j] * u) for j in range(N)]
                d_mu = [np.asarray(self.mon.rate(np.sum((es - hh[j]) ** 2), mm[j], Pmon), dtype=float).ravel()
                        for j in range(N)] if ns else []
                return np.concatenate([self.mat("S", qq, p) @ ee, self.call("eta_dot", qq, ee, tau, p),
                                       *d_hat, *d_mu])

            Z = np.concatenate([q, eta, hats.ravel(), mus.ravel()])
            a = rhs(Z)
            b = rhs(Z + dt / 2 * a)
            c = rhs(Z + dt / 2 * b)
            d = rhs(Z + dt * c)
            X = np.concatenate([Z + dt / 6 * (a + 2 * b + 2 * c + d), [active, dt if switch else since + dt]])
        return rows
