"""Monitoring signals for the switching rule (63)-(65), chosen by name from a registry.

A monitor turns each model's reconstruction error eta_tilde_k = eta - eta_hat_k (60) into a
cost J_k.  It may carry ``n_states`` states per model, integrated with the plant; their rate
is ``rate(err_sq, mu, P)`` and the cost ``cost(err_sq, mu, P)``, with P = [c1, c2, lambda].

* ``instantaneous`` — the paper's (63): J_k = |eta_tilde_k|^2.
* ``memory`` — Narendra & Balakrishnan (1997): J_k = c1 |eta_tilde_k|^2 +
  c2 int_0^t exp(-lambda (t - s)) |eta_tilde_k(s)|^2 ds, i.e. mu_dot = -lambda mu + |eta_tilde|^2.

A monitor with states also gives ``exact_step``: its states one sample period T on, for the
digital controller (loop/digital.py), where over the period eta_tilde(s) = a + b exp(-gamma s)
exactly (the filters' solution under the hold); it receives |a|^2, a.b, |b|^2 and gamma.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca


@dataclass(frozen=True)
class MonitorKind:
    """One monitor of the registry: what the scenario reader, the loop, the notices and the docs
    know of it (nothing outside this module names a monitor)."""

    name: str
    doc: str
    n_states: int
    cost: Callable[[ca.SX, ca.SX, ca.SX], ca.SX]
    rate: Callable[[ca.SX, ca.SX, ca.SX], ca.SX] | None = None
    exact_step: Callable[..., ca.SX] | None = None
    #: Scenario defaults of [monitor] when this monitor is named (chosen by measurement for
    #: ``memory``: docs/choices.md).
    defaults: dict = field(default_factory=dict)
    #: The constants of P = [c1, c2, lambda] its cost and rate read (the others have no effect on it).
    uses: tuple[str, ...] = ()
    #: Its states' start from the measured eta's noise variance (sum of the std^2) and lambda: the
    #: memory's steady level under noise alone (None: a monitor without states).
    start: Callable[[float, float], float] | None = None

    def memory_start(self, variance: float, lam: float) -> float:
        """Where its states start, from the measured eta's noise variance and lambda (:attr:`start`)."""
        if self.start is None:
            raise ValueError(f"monitor {self.name!r} has no states to start")
        return self.start(variance, lam)


def _decayed_integral(lam, kappa, T):
    """int_0^T exp(-lam (T - s)) exp(-kappa s) ds = T exp(-lam T) phi((lam - kappa) T), phi(x) =
    (exp(x) - 1) / x, with phi's series where x is so small that the quotient loses digits."""
    x = (lam - kappa) * T
    phi = ca.if_else(ca.fabs(x) < 1e-5, 1 + x / 2 + x * x / 6, ca.expm1(x) / x)
    return T * ca.exp(-lam * T) * phi


def _memory_step(a2, ab, b2, gamma, mu, lam, T):
    """mu(T) of mu' = -lam mu + |a + b exp(-gamma s)|^2 from mu(0) = mu, exactly."""
    return (ca.exp(-lam * T) * mu + a2 * _decayed_integral(lam, 0, T)
            + 2 * ab * _decayed_integral(lam, gamma, T) + b2 * _decayed_integral(lam, 2 * gamma, T))


#: The monitor of a scenario that names none: the paper's (63).
DEFAULT_MONITOR = "instantaneous"

MONITORS: dict[str, MonitorKind] = {
    m.name: m
    for m in (
        MonitorKind("instantaneous", "eq. (63): J = |eta_tilde|^2", 0, lambda e2, mu, P: e2,
                    defaults={"c1": 1.0, "c2": 1.0, "lambda": 1.0, "hysteresis_factor": 0.0,
                              "hysteresis_margin": 0.0}),
        MonitorKind(
            "memory",
            "Narendra-Balakrishnan (1997): J = c1 |eta_tilde|^2 + c2 int exp(-lambda (t-s)) |eta_tilde(s)|^2 ds",
            1,
            lambda e2, mu, P: P[0] * e2 + P[1] * mu[0],
            lambda e2, mu, P: ca.vertcat(-P[2] * mu[0] + e2),
            lambda a2, ab, b2, gamma, mu, P, T: ca.vertcat(_memory_step(a2, ab, b2, gamma, mu[0], P[2], T)),
            defaults={"c1": 0.0, "c2": 1.0, "lambda": 1.0, "hysteresis_factor": 1.0,
                      "hysteresis_margin": 0.0},
            uses=("c1", "c2", "lambda"),
            start=lambda variance, lam: variance / lam,
        ),
    )
}

__all__ = ["MonitorKind", "MONITORS", "DEFAULT_MONITOR"]
