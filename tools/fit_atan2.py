"""Coefficients of the atan polynomial in cpp/membrane/angle.hpp.

atan(t) = t + t z P(z), z = t^2, on |t| <= tan(pi/8): P of degree 10, fitted by least squares on
400 Chebyshev nodes of z in [0, tan(pi/8)^2] against atan evaluated with 40 digits (mpmath), in
the scaled variable z / z_max for conditioning. Prints the coefficients (P's c0 first) and the
largest relative error of the double-precision Horner evaluation over 1000 points.
Run: pip install mpmath && python tools/fit_atan2.py
"""

import mpmath as mp
import numpy as np

mp.mp.dps = 40
DEGREE = 10
Z_MAX = float(mp.tan(mp.pi / 8) ** 2)


def g(z: float) -> mp.mpf:
    z = mp.mpf(z)
    if z == 0:
        return mp.mpf(-1) / 3
    s = mp.sqrt(z)
    return (mp.atan(s) / s - 1) / z


def main() -> None:
    n = 400
    zs = 0.5 * Z_MAX * (1 - np.cos(np.pi * (np.arange(n) + 0.5) / n))
    a = mp.matrix(n, DEGREE + 1)
    b = mp.matrix(n, 1)
    for i, z in enumerate(zs):
        for j in range(DEGREE + 1):
            a[i, j] = mp.mpf(z / Z_MAX) ** j
        b[i] = g(z)
    coef = mp.lu_solve(a.T * a, a.T * b)
    c = [float(coef[j]) / Z_MAX**j for j in range(DEGREE + 1)]
    ts = np.linspace(0, float(mp.tan(mp.pi / 8)), 1001)[1:]
    z = ts * ts
    p = np.full_like(z, c[-1])
    for cj in c[-2::-1]:
        p = p * z + cj
    approx = ts + ts * (z * p)
    exact = np.array([float(mp.atan(mp.mpf(t))) for t in ts])
    print("max relative error", np.max(np.abs(approx - exact) / exact))
    for cj in c:
        print(repr(cj))


if __name__ == "__main__":
    main()
