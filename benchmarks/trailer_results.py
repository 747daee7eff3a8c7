"""The look-ahead law's zero dynamics in a run, measured: the trailers' link angles and speeds.

    python benchmarks/trailer_results.py [SCENARIO ...]

For each window of each scenario (default: offset-chain-3-noise-free, offset-chain-3 and
chain-3-noise-free run with the look-ahead law): the verdict, the largest |phi_i| (link i's angle
theta_i - theta_{i+1}) and the smallest speed v_{i+1} of each trailer after the first 5 s
(derivation/laws/trailer_dynamics.py: link i is stable while v_{i+1} > 0).  The speeds are those of
the axle midpoints P_i computed from the logged configuration (central differences of the
points, projected on each robot's heading), not from the law.  Exit 1 if a run does not pass,
or a trailer stops or reverses (v_{i+1} <= 0) after 5 s.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from linkedftc import load_scenario, simulate

#: (scenario, overrides): the noise-free and noisy offset chain, and chain-3 with its second law.
RUNS = (("offset-chain-3-noise-free", {}), ("offset-chain-3", {}),
        ("chain-3-noise-free", {"controller.kinematic": "lookahead", "gains.kappa0": 1.0, "gains.ell": 0.5}))
SETTLE = 5.0  # s: the chain starts at rest


def trailer_motion(res) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, phi [samples x N-1], v of robots 2..N [samples x N-1]) of a run of any chain."""
    chain, sc = res.structure.chain, res.scenario
    values = dict(zip(sc.parameter_dict(), sc.plant_parameters, strict=True))  # the plant's geometry
    n = chain.n_robots
    th = [res.column(f"theta{i}") for i in range(1, n + 1)]
    pos = [np.stack([res.column("x"), res.column("y")], axis=1)]  # P_N, then P_{N-1}, ...
    for i in range(n - 1, 0, -1):  # link i: P_i = P_{i+1} + d_i h(theta_{i+1}) + e_i h(theta_i)
        link = chain.links[i - 1]
        d, e = values[link["d"]], (values[link["e"]] if link["e"] else 0.0)
        pos.append(pos[-1] + d * np.stack([np.cos(th[i]), np.sin(th[i])], axis=1)
                   + e * np.stack([np.cos(th[i - 1]), np.sin(th[i - 1])], axis=1))
    pos = pos[::-1]  # P_1 .. P_N
    t = res.t
    v = [np.sum(np.gradient(pos[i], t, axis=0) * np.stack([np.cos(th[i]), np.sin(th[i])], axis=1), axis=1)
         for i in range(1, n)]
    phi = [th[i] - th[i + 1] for i in range(n - 1)]
    return t, np.stack(phi, axis=1), np.stack(v, axis=1)


def rows(name: str, overrides: dict) -> list[dict]:
    res = simulate(load_scenario(name).with_overrides(overrides), progress=False)
    t, phi, v = trailer_motion(res)
    out = []
    for w in res.windows:
        inside = (t >= max(w["start"], SETTLE)) & (t <= w["end"])
        out.append({"scenario": name + (" (lookahead)" if overrides else ""), "window": w["window"],
                    "passed": res.verdict["passed"], "max_phi": np.abs(phi[inside]).max(axis=0),
                    "min_v": v[inside].min(axis=0)})
    return out


def main(names: list[str]) -> int:
    runs = [r for r in RUNS if r[0] in names] if names else list(RUNS)
    runs += [(n, {}) for n in names if n not in {r[0] for r in RUNS}]
    print(f"{'scenario':<32} {'win':>3} {'verdict':>7}  {'max |phi_i| [rad]':<22} {'min v_(i+1) after 5 s [m/s]':<28}")
    bad = 0
    for name, overrides in runs:
        for r in rows(name, overrides):
            ok = bool(r["passed"]) and bool((r["min_v"] > 0).all())
            bad += not ok
            phis = " ".join(f"{x:.3f}" for x in r["max_phi"])
            vs = " ".join(f"{x:.3f}" for x in r["min_v"])
            print(f"{r['scenario']:<32} {r['window']:>3} {'pass' if r['passed'] else 'FAIL':>7}  {phis:<22} "
                  f"{vs:<28}{'' if ok else '   FAILS'}")
    print(f"(pi/2 = {math.pi / 2:.3f}: a link angle there is a jack-knife)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
