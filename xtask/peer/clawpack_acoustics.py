#!/usr/bin/env python3
"""The peer of `cargo xtask bench --accuracy`: PyClaw (Clawpack) on the 2D acoustic plane wave of
examples/acoustics-2d.toml, wave vector 2π(1, 2), T = 0.5, periodic unit square.

`riemann.acoustics_2D` with ρ = K = 1 (c = Z = 1), cell-centre values of the exact solution as
initial data, second order (`order = 2`) with the MC limiter, unsplit (`dimensional_split =
False`) with `transverse_waves = 2`, a fixed time step `Δt = T / ceil(T / (8/9 h))` (Courant
number 8/9 whenever `T / (8/9 h)` is an integer, as for every N that is a multiple of 16; below
it otherwise). The L2 error over (p, u, v) with weights h², divided by √2 to match rsph's
normalisation of the same wave, `(1, k̂)/√2` (Clawpack's is `(1, k̂)`). The wall time is that of
`solver.evolve_to_time` only.

Usage: clawpack_acoustics.py N [N ...] [--repeat R] [--order 1|2]. Prints one JSON object per
line: {"n": N, "l2": ..., "wall": ... (the minimum over R repetitions), "steps": ...}.
"""

import json
import math
import sys
import time

import numpy as np
from clawpack import pyclaw, riemann

T = 0.5
K = (2.0 * math.pi, 4.0 * math.pi)


def exact(x, y, t):
    kn = math.hypot(*K)
    s = np.sin(K[0] * x + K[1] * y - kn * t)
    return s, K[0] / kn * s, K[1] / kn * s


def run(n, order):
    solver = pyclaw.ClawSolver2D(riemann.acoustics_2D)
    solver.dimensional_split = False
    solver.transverse_waves = 2
    solver.order = order
    solver.limiters = pyclaw.limiters.tvd.MC
    solver.bc_lower = [pyclaw.BC.periodic, pyclaw.BC.periodic]
    solver.bc_upper = [pyclaw.BC.periodic, pyclaw.BC.periodic]
    h = 1.0 / n
    steps = math.ceil(T / (8.0 / 9.0 * h) - 1e-9)
    solver.dt_variable = False
    solver.dt_initial = T / steps
    solver.dt = T / steps
    solver.verbosity = 0
    x = pyclaw.Dimension(0.0, 1.0, n, name="x")
    y = pyclaw.Dimension(0.0, 1.0, n, name="y")
    domain = pyclaw.Domain([x, y])
    state = pyclaw.State(domain, 3)
    state.problem_data["rho"] = 1.0
    state.problem_data["bulk"] = 1.0
    state.problem_data["zz"] = 1.0
    state.problem_data["cc"] = 1.0
    xc, yc = state.grid.p_centers
    p, u, v = exact(xc, yc, 0.0)
    state.q[0, ...] = p
    state.q[1, ...] = u
    state.q[2, ...] = v
    solution = pyclaw.Solution(state, domain)
    solver.setup(solution)
    start = time.perf_counter()
    solver.evolve_to_time(solution, T)
    wall = time.perf_counter() - start
    if abs(solution.t - T) > 1e-12:
        raise SystemExit(f"PyClaw stopped at t = {solution.t}, not {T}")
    pe, ue, ve = exact(xc, yc, T)
    q = solution.state.q
    err2 = ((q[0] - pe) ** 2 + (q[1] - ue) ** 2 + (q[2] - ve) ** 2).sum() * h * h
    return math.sqrt(err2) / math.sqrt(2.0), wall, steps


def main():
    args = sys.argv[1:]
    repeat, order, sizes = 1, 2, []
    it = iter(args)
    for a in it:
        if a == "--repeat":
            repeat = int(next(it))
        elif a == "--order":
            order = int(next(it))
        else:
            sizes.append(int(a))
    if not sizes:
        raise SystemExit(__doc__)
    for n in sizes:
        best = None
        for _ in range(repeat):
            l2, wall, steps = run(n, order)
            best = wall if best is None else min(best, wall)
        print(json.dumps({"n": n, "l2": l2, "wall": best, "steps": steps}), flush=True)


if __name__ == "__main__":
    main()
