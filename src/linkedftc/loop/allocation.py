"""Torque allocation within per-wheel limits, inside the compiled step (issue 10, item 1).

The dynamic law (52) asks G u = v of the wheels its pattern sigma_k assumes working (G = M1bar^-1
Bbar sigma_k: the assumed-failed wheels' columns are zero).  Without limits u = G^+ v, the
minimum-norm solution.  With |u_j| <= tau_max,j (scenarios/limits.py):

* :func:`clip_allocation` saturates G^+ v (the naive baseline);
* :func:`rpi_allocation` is the redistributed pseudo-inverse (Virnig and Bodden 1994; Bodson
  2002): the wheels beyond their limit are held at it and the rest of the request goes again to
  the others through the pseudo-inverse of their columns, one round per wheel at most;
* :func:`exact_allocation` adds what RPI lacks for a request beyond the limits: the least-squares
  optimum on the box, the nearest point of the zonotope {G u : |u| <= tau_max} (the allocation is
  planar, G has two rows, so that point lies on one of its 2 n edges).

Both give exactly zero to the wheels the law assumes failed.  Every operation is SX, so the
allocation is compiled with the rest of the step; :func:`allocation_report` gives the residual
|G u - v| and the number of wheels at their limit for the log.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

SINGULAR = 1e-12  # det(G W G^T) below SINGULAR tr(G W G^T)^2: fewer than two independent free columns


def _pinv_gram(A: ca.SX) -> ca.SX:
    """(G W G^T)^+ of the 2x2 Gram matrix A: its inverse when regular; A / tr(A)^2 when it has
    rank one (A = lambda e e^T, so A^+ = e e^T / lambda); zero when no column is free."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    tr = A[0, 0] + A[1, 1]
    inv = ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det
    return ca.if_else(det > SINGULAR * tr * tr, inv, A / (tr * tr + 1e-300))


def clip_allocation(u: ca.SX, tau_max: ca.SX) -> ca.SX:
    """The minimum-norm torques ``u`` saturated wheel by wheel."""
    return ca.fmin(ca.fmax(u, -tau_max), tau_max)


def rpi_allocation(G: ca.SX, v: ca.SX, working: ca.SX, tau_max: ca.SX) -> ca.SX:
    """u with G u = v where the working wheels can give it within their limits, by the
    redistributed pseudo-inverse; ``working`` is the law's sigma_k (1 working, 0 failed)."""
    n = G.shape[1]
    free, held = working, ca.SX.zeros(n)
    u = ca.SX.zeros(n)
    for _ in range(n):
        Gf = G @ ca.diag(free)
        u = held + Gf.T @ (_pinv_gram(Gf @ Gf.T) @ (v - G @ held))
        over = free * (ca.fabs(u) > tau_max)
        held = ca.if_else(over, ca.sign(u) * tau_max, held)
        free = free * (1 - over)
    return clip_allocation(u, tau_max) * working


def _edge_projection(G: ca.SX, v: ca.SX, working: ca.SX, tau_max: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The torques of the point of the zonotope {G u : |u_j| <= tau_max,j} nearest to v, when v is
    outside it, and that point's residual.  In the plane (G has two rows) the zonotope's boundary
    is made of its edges: the edge of outer normal n (g_i turned by +-90 deg) has every working
    wheel j with n^T g_j != 0 at the limit signed like n^T g_j, and the wheels parallel to g_i
    (g_i itself, and e.g. both wheels of a robot that can only push along one direction) moving
    together along it; the nearest point is the best projection of v on those 2 n segments."""
    n = G.shape[1]
    best_u, best_r = ca.SX.zeros(n), ca.SX(ca.inf)
    for i in range(n):
        g = G[:, i]
        for side in (1.0, -1.0):
            normal = side * ca.vertcat(-g[1], g[0])
            at_limit: Any = []  # SX entries, then their vertcat
            along: Any = []
            for j in range(n):
                a = ca.dot(normal, G[:, j])
                parallel = ca.fabs(a) <= 1e-9 * ca.norm_2(normal) * ca.norm_2(G[:, j]) + 1e-300
                at_limit.append(ca.if_else(parallel, 0, ca.sign(a) * tau_max[j]) * working[j])
                along.append(ca.if_else(parallel, ca.sign(ca.dot(g, G[:, j])) * tau_max[j], 0) * working[j])
            at_limit, along = ca.vertcat(*at_limit), ca.vertcat(*along)
            along[i], at_limit[i] = tau_max[i] * working[i], 0  # g_i itself, whatever round-off says
            g_edge = G @ along  # the edge: G at_limit + lambda g_edge, |lambda| <= 1
            lam = ca.fmin(ca.fmax(ca.dot(g_edge, v - G @ at_limit) / (ca.dot(g_edge, g_edge) + 1e-300), -1), 1)
            u = at_limit + lam * along
            r = ca.if_else(working[i] > 0, ca.norm_2(G @ u - v), ca.inf)
            better = r < best_r
            best_u, best_r = ca.if_else(better, u, best_u), ca.if_else(better, r, best_r)
    return best_u, best_r


def exact_allocation(G: ca.SX, v: ca.SX, working: ca.SX, tau_max: ca.SX) -> ca.SX:
    """The redistributed pseudo-inverse where it meets the request; otherwise (v beyond what the
    working wheels can give) the least-squares optimum on the box, the nearest point of the
    zonotope G box (:func:`_edge_projection`): whichever leaves the smaller residual."""
    u_rpi = rpi_allocation(G, v, working, tau_max)
    u_edge, r_edge = _edge_projection(G, v, working, tau_max)
    return ca.if_else(ca.norm_2(G @ u_rpi - v) <= r_edge, u_rpi, u_edge)


def allocation_report(G: ca.SX, v: ca.SX, u: ca.SX, tau_max: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(|G u - v|, how many wheels are at their limit) of an allocation."""
    return ca.norm_2(G @ u - v), ca.sum1(ca.fabs(u) >= tau_max * (1 - 1e-12))


__all__ = ["clip_allocation", "rpi_allocation", "exact_allocation", "allocation_report"]
