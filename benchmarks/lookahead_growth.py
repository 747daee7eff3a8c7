"""The look-ahead law's cost with N, measured (docs/choices.md, "The look-ahead law for every chain").

    python benchmarks/lookahead_growth.py [N_MAX]

For chains of N = 2 .. N_MAX (default 10) robots with every hinge 0.15 m off the axle: CPU seconds
of the law's derivation and of its zero dynamics, of the SymPy -> CasADi conversion, and the
instructions of eta_c and eta_c_dot (CasADi, with its cse).  Descriptions are capped at fewer
robots today (the closed-form dynamics), not this law: the cap is lifted for the measurement.
"""

from __future__ import annotations

import sys
import time

import casadi as ca

from linkedftc.derivation.description import reader as description
from linkedftc.derivation.emission.to_casadi import to_sx
from linkedftc.derivation.laws.lookahead_law import derive_lookahead_law
from linkedftc.derivation.laws.trailer_dynamics import trailer_zero_dynamics


def main(n_max: int) -> int:
    description.MAX_ROBOTS = max(description.MAX_ROBOTS, n_max)
    print("N | law (s) | zero dynamics (s) | to SX (s) | instructions eta_c / eta_c_dot")
    for n in range(2, n_max + 1):
        m = description.read_description({"robots": n, "links": [{"e": 0.15}] * (n - 1)}, "bench",
                                         default_name=f"oc{n}")
        t = time.process_time()
        law = derive_lookahead_law(m)
        t_law = time.process_time() - t
        t = time.process_time()
        trailer_zero_dynamics(m)
        t_zd = time.process_time() - t
        syms = [*m.q, *m.eta, *law["ref"], *law["gains"], *m.parameters]
        x = ca.SX.sym("x", len(syms))
        t = time.process_time()
        sx = to_sx([law["eta_c"], law["eta_c_dot"]], {s: x[i] for i, s in enumerate(syms)}, sympy_cse=False)
        t_sx = time.process_time() - t
        ni = [ca.Function("f", [x], [s], {"cse": True}).n_instructions() for s in sx]
        print(f"{n} | {t_law:.2f} | {t_zd:.2f} | {t_sx:.2f} | {ni[0]} / {ni[1]}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 10))
