#!/usr/bin/env python3
"""Exact pressure histories of the pulse scattered by a rigid cylinder.

Second Computational Aeroacoustics Workshop (Tam & Hardin, eds., NASA CP-3352, 1997),
Category 1, Problem 1: linear acoustics with c = 1, a rigid cylinder of radius a = 0.5 at the
origin, initial pressure p0 = exp(-b((x - 4)^2 + y^2)) with b = ln 2 / 0.2^2, fluid at rest.
The probes are A, B, C at r = 5, th = 90, 135, 180 degrees.

The solution of this initial-value problem is p = cos(t sqrt(L)) p0, L = -Laplacian outside the
cylinder with dp/dr = 0 on it, expanded in the generalized eigenfunctions of L
(docs/theory.md §14): with

    psi_n(w, r) = J_n(w r) cos(al_n) - Y_n(w r) sin(al_n),   tan(al_n) = J_n'(w a) / Y_n'(w a),

(psi_n' = 0 at r = a) and the Weber transform of the angular modes p0_n of p0,

    p(r, th, t) = sum_n cos(n th) int_0^inf cos(w t) w P_n(w) psi_n(w, r) dw,
    P_n(w) = int_a^inf p0_n(s) psi_n(w, s) s ds,
    p0_n(s) = eps_n exp(-b (s - 4)^2) I_n(8 b s) exp(-8 b s),   eps_0 = 1, eps_n = 2.

Without the cylinder (al_n = 0) this is the free field, whose Hankel transform is closed:
p_inc = int_0^inf cos(w t) w F(w) J0(w r_s) dw, F(w) = exp(-w^2 / (4 b)) / (2 b), r_s = |x - (4, 0)|,
and P_n = eps_n F(w) J_n(4 w) cos(al_n) - sin(al_n) G_n(w), G_n(w) = int p0_n(s) Y_n(w s) s ds. So

    p = p_inc + sum_n cos(n th) int_0^inf cos(w t) w [P_n psi_n(w, r) - eps_n F J_n(4 w) J_n(w r)] dw,

whose terms all carry sin(al_n), negligible beyond n ~ w a + 30: 60 modes are enough for w <= 45.
G_n is a Gauss-Legendre quadrature over s in [2.6, 5.4] (p0_n < 1e-14 outside), with Y_n(w s) by
forward recurrence in n (stable). The workshop's published form (the frequency response with
outgoing Hankel functions) also holds the wave the cylinder scattered, at t < 0, from the
converging pulse of which p0 is the focus; `--check` measures that difference at the probes.

Usage:
    exact.py [--out FILE]   writes t, p_A, p_B, p_C for 0 <= t <= 10 (step 0.01)
    exact.py --check        checks the solution (see `check`), exits 1 on a failure
"""

import argparse
import math
import sys

import numpy as np
from scipy import special

A = 0.5
SOURCE = 4.0
B = math.log(2.0) / 0.04
PROBES = {"A": (5.0, 90.0), "B": (5.0, 135.0), "C": (5.0, 180.0)}


def gauss(lo, hi, panels, order=10):
    """Composite Gauss-Legendre nodes and weights on [lo, hi]."""
    x, wt = np.polynomial.legendre.leggauss(order)
    e = np.linspace(lo, hi, panels + 1)
    a, b = e[:-1, None], e[1:, None]
    return (0.5 * (b - a) * x + 0.5 * (b + a)).ravel(), (0.5 * (b - a) * wt + 0.0 * x).ravel()


def finite(v):
    """Products sin(al_n) Y_n that overflow are below 1e-300: they are zero."""
    return np.where(np.isfinite(v), v, 0.0)


class Solution:
    """The spectral amplitudes of the scattered part, for a set of frequencies."""

    def __init__(self, w_max=45.0, panels=225, modes=60, s_panels=28):
        self.w, self.q = gauss(0.0, w_max, panels)
        self.modes = modes
        w = self.w
        self.f = np.exp(-w * w / (4.0 * B)) / (2.0 * B)
        s, qs = gauss(SOURCE - 1.4, SOURCE + 1.4, s_panels, 8)
        ws = np.multiply.outer(w, s)
        y_prev, y = -special.y1(ws), special.y0(ws)  # Y_{n-1}, Y_n with Y_{-1} = -Y_1
        self.sin, self.cos, self.p = [], [], []
        with np.errstate(all="ignore"):
            for n in range(modes + 1):
                eps = 1.0 if n == 0 else 2.0
                jp, yp = special.jvp(n, w * A), special.yvp(n, w * A)
                # Where Y_n'(w a) overflows (scipy returns inf or nan), al_n = 0 to double
                # precision (the sign of psi_n cancels in P_n psi_n).
                d = np.hypot(jp, yp)
                ok = np.isfinite(yp)
                sa = np.where(ok, jp / d, 0.0)
                ca = np.where(ok, yp / d, 1.0)
                p0n = eps * np.exp(-B * (s - SOURCE) ** 2) * special.ive(n, 8.0 * B * s)
                g = y @ (p0n * s * qs)
                big_p = eps * self.f * special.jv(n, SOURCE * w) * ca - finite(sa * g)
                self.sin.append(sa)
                self.cos.append(ca)
                self.p.append(big_p)
                y_prev, y = y, (2.0 * n / ws) * y - y_prev if n > 0 else -y_prev

    def scattered_spectrum(self, r, th):
        """w times the bracket of the module docstring, summed over n, at (r, th)."""
        w = self.w
        out = np.zeros_like(w)
        with np.errstate(all="ignore"):
            for n in range(self.modes + 1):
                eps = 1.0 if n == 0 else 2.0
                jn = special.jv(n, w * r)
                psi = self.cos[n] * jn - finite(self.sin[n] * special.yv(n, w * r))
                term = self.p[n] * psi - eps * self.f * special.jv(n, SOURCE * w) * jn
                out += math.cos(n * th) * term
        return w * out

    def incident_spectrum(self, r, th):
        rs = math.hypot(r * math.cos(th) - SOURCE, r * math.sin(th))
        return self.w * self.f * special.j0(self.w * rs)

    def field(self, r, th, t, incident=True, scattered=True):
        """p(r, th, t) (or one of its parts) at the times t."""
        s = np.zeros_like(self.w)
        if incident:
            s = s + self.incident_spectrum(r, th)
        if scattered:
            s = s + self.scattered_spectrum(r, th)
        return np.cos(np.outer(t, self.w)) @ (s * self.q)

    def probes(self, t, **kw):
        return {k: self.field(r, math.radians(d), t, **kw) for k, (r, d) in PROBES.items()}


def published(sol, r, th, t):
    """The workshop's form: Re int w F [J0(w r_s) + sum_n C_n H_n(w r) cos(n th)] e^{-iwt} dw,
    C_n = -eps_n J_n(4 w) J_n'(w a) / H_n'(w a)."""
    w = sol.w
    total = special.j0(w * math.hypot(r * math.cos(th) - SOURCE, r * math.sin(th))) + 0j
    with np.errstate(all="ignore"):
        for n in range(sol.modes + 1):
            eps = 1.0 if n == 0 else 2.0
            jp = special.jvp(n, w * A)
            hp = jp + 1j * special.yvp(n, w * A)
            term = -eps * special.jv(n, SOURCE * w) * jp * (special.hankel1(n, w * r) / hp)
            total += np.where(np.isfinite(term), term, 0.0) * math.cos(n * th)
    return np.real(np.exp(-1j * np.outer(t, w)) @ (w * sol.f * total * sol.q))


def check():
    """Checks independent of the expansion's construction; returns the failures."""
    failures = []

    def expect(name, value, bound):
        ok = value <= bound
        print(f"{'ok  ' if ok else 'FAIL'} {name}: {value:.2e} (bound {bound:.0e})", flush=True)
        if not ok:
            failures.append(name)

    sol = Solution()
    zero = np.array([0.0])
    # 1. The free field at t = 0 is p0 (the Hankel transform of the Gaussian).
    err = max(
        abs(sol.field(SOURCE + d, 0.0, zero, scattered=False)[0] - math.exp(-B * d * d))
        for d in [0.0, 0.1, 0.2, 0.35, 0.6]
    )
    expect("free field at t = 0 equals p0", err, 1e-10)
    # 2. The scattered part vanishes at t = 0 (the Weber transform inverts), near the cylinder,
    #    at the probes and across the pulse.
    pts = [(0.55, 0.0), (0.6, 2.0), (1.5, 3.1), (3.9, 0.0), (4.0, 0.05), (4.1, -0.04), (5.0, 1.57)]
    err = max(abs(sol.field(r, th, zero, incident=False)[0]) for r, th in pts)
    expect("scattered part at t = 0", err, 1e-9)
    # 3. Causality: p0 is below 1e-9 beyond 1.1 from its centre, so the pulse reaches the wall
    #    (3.5 from the centre) after t = 2.4 and, scattered, the probes after t = 7.2 (the
    #    shortest path source -> wall -> A is 8.3).
    t = np.linspace(0.0, 7.2, 73)
    err = max(np.max(np.abs(v)) for v in sol.probes(t, incident=False).values())
    expect("scattered part at A, B, C before its arrival", err, 1e-8)
    t = np.linspace(0.0, 2.4, 25)
    err = max(np.max(np.abs(sol.field(0.5, th, t, incident=False))) for th in [0.0, 1.0, 3.14])
    expect("scattered part on the wall before the pulse", err, 1e-8)
    # 4. The rigid wall: dp/dr = 0 at r = a (centred differences), relative to the field's size.
    t = np.linspace(3.0, 6.0, 31)
    d = 1e-4
    worst, size = 0.0, 0.0
    for th in [0.0, 0.8, 1.6, 3.1]:
        up, mid, down = (sol.field(A + e, th, t) for e in (d, 0.0, -d))
        worst = max(worst, np.max(np.abs(up - down)) / (2 * d))
        size = max(size, np.max(np.abs(mid)))
    expect("dp/dr on the wall / max |p| on the wall", worst / size, 1e-6)
    # 5. Truncation: more modes, frequencies and quadrature nodes.
    t = np.linspace(6.0, 10.0, 41)
    ref = sol.probes(t)
    for name, kw in [
        ("80 modes instead of 60", {"modes": 80}),
        ("twice the frequency panels", {"panels": 450}),
        ("w_max = 52", {"w_max": 52.0, "panels": 260}),
        ("twice the radial panels", {"s_panels": 56}),
    ]:
        other = Solution(**kw).probes(t)
        expect(name, max(np.max(np.abs(other[k] - ref[k])) for k in ref), 1e-10)
    # 6. scipy's Bessel functions against mpmath.
    import mpmath

    err = 0.0
    for n in [0, 1, 7, 30]:
        for x in [0.3, 2.5, 11.0, 37.0]:
            dy = float(mpmath.diff(lambda z: mpmath.bessely(n, z), x))
            err = max(
                err,
                abs(special.yvp(n, x) - dy) / max(1.0, abs(dy)),
                abs(special.jv(n, x) - float(mpmath.besselj(n, x))),
            )
    expect("scipy's J_n and Y_n' against mpmath", err, 1e-12)
    # 7. The stored histories (exact.csv beside this script) are this solution.
    import os

    stored = np.loadtxt(os.path.join(os.path.dirname(__file__), "exact.csv"), delimiter=",",
                        skiprows=1)
    again = sol.probes(stored[:, 0])
    err = max(np.max(np.abs(again[k] - stored[:, 1 + i])) for i, k in enumerate("ABC"))
    expect("exact.csv reproduced", err, 1e-11)
    # 8. The published form differs by the wave scattered before t = 0: measured, not a check.
    diff = max(
        np.max(np.abs(published(sol, r, math.radians(deg), t) - ref[k]))
        for k, (r, deg) in PROBES.items()
    )
    peak = min(np.max(np.abs(v)) for v in ref.values())
    print(f"     published form - this solution at A, B, C, 6 <= t <= 10: {diff:.2e} "
          f"({diff / peak:.1e} of the smallest peak)")
    return failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="-")
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    if a.check:
        sys.exit(1 if check() else 0)
    t = np.round(np.arange(0, 1001) * 0.01, 10)
    p = Solution().probes(t)
    out = sys.stdout if a.out == "-" else open(a.out, "w")
    out.write("t,A,B,C\n")
    for i, ti in enumerate(t):
        out.write(f"{ti:.2f},{p['A'][i]:.12e},{p['B'][i]:.12e},{p['C'][i]:.12e}\n")


if __name__ == "__main__":
    main()
