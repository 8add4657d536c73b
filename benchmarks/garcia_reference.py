"""Garcia et al. (1998) simplest walking model, beta -> 0 equations, solved with scipy
(rtol 1e-12): long- and short-period fixed points, periods and multipliers of the reduced
(theta, theta_dot) map at slope 0.009 rad. Reference values for tests/test_classical.py."""
import numpy as np, math
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve
g = 0.009
def f(t, y):
    th, ph, thd, phd = y
    thdd = math.sin(th - g)
    phdd = thdd + thd**2*math.sin(ph) - math.cos(th - g)*math.sin(ph)
    return [thd, phd, thdd, phdd]
def hs(t, y): return y[1] - 2*y[0]
hs.terminal = True; hs.direction = 1
def step(z):
    th, thd = z
    y0 = [th, 2*th, thd, thd*(1-math.cos(2*th))]
    # skip the start (phi-2theta=0 at t=0) and the mid-stance scuff: require t>1
    sol = solve_ivp(f, [0, 1.0], y0, rtol=1e-12, atol=1e-12)
    sol2 = solve_ivp(f, [1.0, 10], sol.y[:, -1], rtol=1e-12, atol=1e-12, events=hs)
    t = sol2.t_events[0][0]; y = sol2.y_events[0][0]
    thm, phm, thdm, phdm = y
    c = math.cos(2*thm)
    return np.array([-thm, c*thdm]), t, y
for guess in [(0.2003, -0.1998), (0.1939, -0.2037)]:
    z = fsolve(lambda z: step(z)[0]-z, guess, xtol=1e-13)
    zz, T, y = step(z)
    # Jacobian of the 2D reduced map (theta, thetadot) - Garcia's 4D map has 2 zero eigenvalues
    J = np.zeros((2,2)); e=1e-6
    for j in range(2):
        dz = np.zeros(2); dz[j]=e
        J[:, j] = (step(z+dz)[0]-step(z-dz)[0])/(2*e)
    print(z, T, np.linalg.eigvals(J), np.abs(np.linalg.eigvals(J)))
