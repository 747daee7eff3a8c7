"""Monitoring signals for the switching rule (63)-(65), chosen by name from a registry.

A monitor turns each model's reconstruction error eta_tilde_k = eta - eta_hat_k (60) into a
cost J_k.  It may carry ``n_states`` states per model, integrated with the plant; their rate
is ``rate(err_sq, mu, P)`` and the cost ``cost(err_sq, mu, P)``, with P = [c1, c2, lambda].

* ``instantaneous`` — the paper's (63): J_k = |eta_tilde_k|^2.
* ``memory`` — Narendra & Balakrishnan (1997): J_k = c1 |eta_tilde_k|^2 +
  c2 int_0^t exp(-lambda (t - s)) |eta_tilde_k(s)|^2 ds, i.e. mu_dot = -lambda mu + |eta_tilde|^2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca


@dataclass(frozen=True)
class MonitorKind:
    name: str
    doc: str
    n_states: int
    cost: Callable[[ca.SX, ca.SX, ca.SX], ca.SX]
    rate: Callable[[ca.SX, ca.SX, ca.SX], ca.SX] | None = None
    #: Scenario defaults of [monitor] when this monitor is named (chosen by measurement for
    #: ``memory``: docs/choices.md).
    defaults: dict = field(default_factory=dict)


MONITORS: dict[str, MonitorKind] = {
    m.name: m
    for m in (
        MonitorKind("instantaneous", "eq. (63): J = |eta_tilde|^2", 0, lambda e2, mu, P: e2,
                    defaults={"c1": 1.0, "c2": 1.0, "lambda": 1.0, "hysteresis_factor": 0.0,
                              "hysteresis_margin": 0.0}),
        MonitorKind(
            "memory",
            "J = c1 |eta_tilde|^2 + c2 int exp(-lambda (t-s)) |eta_tilde(s)|^2 ds",
            1,
            lambda e2, mu, P: P[0] * e2 + P[1] * mu[0],
            lambda e2, mu, P: ca.vertcat(-P[2] * mu[0] + e2),
            defaults={"c1": 0.0, "c2": 1.0, "lambda": 1.0, "hysteresis_factor": 1.0,
                      "hysteresis_margin": 0.0},
        ),
    )
}
