"""Least-squares fit of the GRF shape coefficients of method.md 4, eqs 7-9, to grf_landmarks.csv.

  F_x(u) = sum_k a_xk sin(2 k pi u),  F_y(u) = sum_k a_yk sin(k pi u),  F_z(u) = sum_k a_zk sin(k pi u),
  k = 1..3, u = t / T_stance.  The landmarks are interpolated by a monotone cubic (PCHIP) onto 201
  points first so that the fit weights the whole stance evenly.  Prints grf_fit.json (committed).
Run:  .tools/venv/bin/python sim/walk/data/fit_grf.py > sim/walk/data/grf_fit.json
"""
import json, os
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
rows = [l for l in open(os.path.join(here, "grf_landmarks.csv")) if l.strip() and not l.startswith("#")]
data = np.array([[float(v) for v in l.split(",")] for l in rows[1:]])
u, fy, fx, fz = data.T

def pchip(x, y, xq):
    h = np.diff(x); d = np.diff(y) / h
    m = np.zeros_like(y)
    for i in range(1, len(x) - 1):
        if d[i - 1] * d[i] > 0:
            w1, w2 = 2 * h[i] + h[i - 1], h[i] + 2 * h[i - 1]
            m[i] = (w1 + w2) / (w1 / d[i - 1] + w2 / d[i])
    m[0], m[-1] = d[0], d[-1]
    i = np.clip(np.searchsorted(x, xq) - 1, 0, len(x) - 2)
    t = (xq - x[i]) / h[i]
    h00, h10, h01, h11 = 2*t**3 - 3*t**2 + 1, t**3 - 2*t**2 + t, -2*t**3 + 3*t**2, t**3 - t**2
    return h00 * y[i] + h10 * h[i] * m[i] + h01 * y[i + 1] + h11 * h[i] * m[i + 1]

uq = np.linspace(0, 1, 201)
out = {"source": "grf_landmarks.csv", "basis": {"x": "sin(2 k pi u)", "y": "sin(k pi u)", "z": "sin(k pi u)"}}
for name, f, mult in (("x", fx, 2), ("y", fy, 1), ("z", fz, 1)):
    A = np.stack([np.sin(mult * k * np.pi * uq) for k in (1, 2, 3)], axis=1)
    target = pchip(u, f, uq)
    a, *_ = np.linalg.lstsq(A, target, rcond=None)
    out["a_" + name] = [round(float(v), 6) for v in a]
    out["rms_" + name] = round(float(np.sqrt(np.mean((A @ a - target) ** 2))), 6)
print(json.dumps(out, indent=2))
