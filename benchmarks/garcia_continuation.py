"""Garcia et al. (1998) simplest walking model, beta -> 0 equations (scipy, rtol 1e-12):
continuation of the long-period gait in slope gamma, the period-doubling slope of the
period-one gait (a multiplier of the reduced (theta, theta_dot) map through -1), and the
period-two gait past it, continued up to its own doubling (the start of Garcia's cascade).
Reference values for tests/test_continuation.py. Run: python benchmarks/garcia_continuation.py
(about 15 s). Measured (2026-12): period doubling of the period-one gait at
gamma = 0.0150884 (Garcia: 0.0151); period-two gait at gamma = 0.0155: theta = 0.242923 /
0.235236, theta_dot = -0.236517 / -0.230689, two-step period 7.81540, multipliers of P^2
|lambda| = 0.614, 0.142; the period-two gait loses stability (the next doubling of the
cascade) between gamma = 0.01750 and 0.01775."""
import math
import sys

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve


def make_step(g):
    def f(t, y):
        th, ph, thd, phd = y
        thdd = math.sin(th - g)
        phdd = thdd + thd ** 2 * math.sin(ph) - math.cos(th - g) * math.sin(ph)
        return [thd, phd, thdd, phdd]

    def hs(t, y):
        return y[1] - 2 * y[0]
    hs.terminal, hs.direction = True, 1

    def step(z):
        th, thd = z
        y0 = [th, 2 * th, thd, thd * (1 - math.cos(2 * th))]
        s1 = solve_ivp(f, [0, 1.0], y0, rtol=1e-12, atol=1e-12)          # skip the mid-stance scuff
        s2 = solve_ivp(f, [1.0, 10], s1.y[:, -1], rtol=1e-12, atol=1e-12, events=hs)
        if not len(s2.t_events[0]):
            raise RuntimeError("no heel strike")
        thm, _, thdm, _ = s2.y_events[0][0]
        return np.array([-thm, math.cos(2 * thm) * thdm]), s2.t_events[0][0]
    return step


def iterate(step, z, k):
    T = 0.0
    for _ in range(k):
        z, t = step(z)
        T += t
    return z, T


def fixed_point(g, guess, k=1):
    step = make_step(g)
    z = fsolve(lambda z: iterate(step, z, k)[0] - z, guess, xtol=1e-13)
    J = np.zeros((2, 2))
    e = 1e-6
    for j in range(2):
        dz = np.zeros(2)
        dz[j] = e
        J[:, j] = (iterate(step, z + dz, k)[0] - iterate(step, z - dz, k)[0]) / (2 * e)
    lam = np.linalg.eigvals(J)
    return z, iterate(step, z, k)[1], lam[np.argsort(-np.abs(lam))]


def main():
    z = np.array([0.2003, -0.1998])
    print("period-one gait (theta, theta_dot), period, multipliers of the reduced map")
    for g in (0.009, 0.011, 0.013, 0.014, 0.0145, 0.015, 0.0155):
        z, T, lam = fixed_point(g, z)
        print(f"  gamma {g:.4f}: theta {z[0]:.7f} theta_dot {z[1]:.7f} T {T:.5f} lambda {np.round(lam, 5)}")
    z15 = fixed_point(0.015, z)[0]

    def pd(g):
        _, _, lam = fixed_point(g, z15)
        return 1.0 + float(np.min(lam.real)) if np.all(np.abs(lam.imag) < 1e-12) else 1.0
    g_pd = brentq(pd, 0.0145, 0.0155, xtol=1e-8)
    print(f"period doubling of the period-one gait at gamma = {g_pd:.7f}")

    z1, _, _ = fixed_point(0.0155, z15)
    print("period-two gait (both section points), period of two steps, multipliers of P^2")
    y, y_prev = z1 + np.array([0.004, -0.003]), None      # y_prev: a solution, never the guess
    last = None
    for g in np.round(np.arange(0.0155, 0.01801, 0.00025), 5):
        guess = y if y_prev is None else 2 * y - y_prev
        try:
            y_new, T, lam = fixed_point(g, guess, k=2)
        except RuntimeError as err:
            print(f"  gamma {g:.5f}: {err} (branch not followed further)")
            break
        y_prev, y = (y if g > 0.0155 else None), y_new
        y_other = make_step(g)(y)[0]
        sep = np.linalg.norm(y_other - y)
        if sep < 1e-6:
            print(f"  gamma {g:.5f}: collapsed onto the period-one gait (branch not followed further)")
            break
        print(f"  gamma {g:.5f}: theta {y[0]:.6f} / {y_other[0]:.6f}, theta_dot {y[1]:.6f} / {y_other[1]:.6f}, "
              f"T2 {T:.5f}, |P(x)-x| {sep:.4f}, |lambda| {np.round(np.abs(lam), 4)}")
        if last is not None and last < 1 <= np.max(np.abs(lam)):
            print(f"  period-two gait loses stability between {g - 0.00025:.5f} and {g:.5f}")
        last = np.max(np.abs(lam))
    return 0


if __name__ == "__main__":
    sys.exit(main())
