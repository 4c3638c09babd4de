#!/usr/bin/env python3
"""Side-by-side: this project's unscented Kalman filter against FilterPy's.

Runs, in one go and on identical data:

1. `cargo run --release -p kalman --example ukf_dump`: our `Ukf` on two
   standard nonlinear benchmarks, writing the data (inputs, observer
   positions, measurements), the configuration and our estimate and
   covariance after every step to JSON:
   (a) the univariate non-stationary growth model,
       x_k = x/2 + 25x/(1 + x^2) + 8cos(1.2k) + w,  y = x^2/20 + v,
       Q = 10, R = 1 (8cos(1.2k) passed as the input u);
   (b) bearing-only tracking of a constant-velocity target from a
       manoeuvring observer (east, then north after step 60; bearing
       alone, no range), the observer position passed as the model's
       theta; units km and s (covariance entries of order 1e-2, so that
       the absolute 1e-9 is a strict test). Every bearing stays inside
       (0, pi/2), away from the +-pi
       wrap, so neither side needs a residual hook; the script checks that
       every measurement sigma point FilterPy formed lies in (-pi/2, pi).
2. FilterPy's `UnscentedKalmanFilter` with the same
   `MerweScaledSigmaPoints(n, alpha, beta, kappa)`, `predict(u=...)` then
   `update(z, obs=...)` at every step.
3. The max abs difference of every state estimate and covariance entry
   over both runs; asserts it is <= 1e-9. The last line printed is
   `ukf_max_abs_diff_vs_filterpy: X`.

The script makes its own virtual environment (`benches/.venv-filterpy`,
FilterPy and numpy from PyPI, shared with `filterpy_compare.py`) and
re-runs itself inside it.

Usage: python3 benches/filterpy_ukf_compare.py
"""

import json
import math
import os
import subprocess
import sys
import tempfile

from filterpy_venv import ensure_venv, in_venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOLERANCE = 1e-9


def run_ours():
    out = os.path.join(tempfile.mkdtemp(prefix="filterpy_ukf_compare_"), "dump.json")
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "kalman",
           "--example", "ukf_dump", "--", out]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    with open(out) as f:
        return json.load(f)


def max_diff(ours_x, ours_p, theirs_x, theirs_p):
    import numpy as np
    dx = float(np.max(np.abs(np.array(ours_x) - np.array(theirs_x))))
    dp = float(np.max(np.abs(np.array(ours_p) - np.array(theirs_p))))
    return dx, dp


def growth(d):
    import numpy as np
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    def fx(x, dt, u):
        return np.array([0.5 * x[0] + 25.0 * x[0] / (1.0 + x[0] ** 2) + u])

    def hx(x):
        return np.array([x[0] ** 2 / 20.0])

    points = MerweScaledSigmaPoints(1, alpha=d["alpha"], beta=d["beta"], kappa=d["kappa"])
    ukf = UnscentedKalmanFilter(dim_x=1, dim_z=1, dt=1.0, fx=fx, hx=hx, points=points)
    ukf.x = np.array(d["x0"], dtype=float)
    ukf.P = np.array(d["p0"], dtype=float).reshape(1, 1)
    ukf.Q = np.array([[d["q"]]])
    ukf.R = np.array([[d["r"]]])
    xs, ps = [], []
    for u, y in zip(d["u"], d["y"]):
        ukf.predict(u=u)
        ukf.update(np.array([y]))
        xs.append(ukf.x.copy())
        ps.append(ukf.P.flatten(order="F"))
    return xs, ps


def bearing(d):
    import numpy as np
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    def fx(x, dt):
        return np.array([x[0] + dt * x[1], x[1], x[2] + dt * x[3], x[3]])

    def hx(x, obs):
        return np.array([math.atan2(x[2] - obs[1], x[0] - obs[0])])

    points = MerweScaledSigmaPoints(4, alpha=d["alpha"], beta=d["beta"], kappa=d["kappa"])
    ukf = UnscentedKalmanFilter(dim_x=4, dim_z=1, dt=d["dt"], fx=fx, hx=hx, points=points)
    ukf.x = np.array(d["x0"], dtype=float)
    ukf.P = np.array(d["p0"], dtype=float).reshape(4, 4, order="F")
    ukf.Q = np.array(d["q"], dtype=float).reshape(4, 4, order="F")
    ukf.R = np.array([[d["r"]]])
    xs, ps = [], []
    lo, hi = math.inf, -math.inf
    for obs, y in zip(d["obs"], d["y"]):
        ukf.predict()
        ukf.update(np.array([y]), obs=obs)
        lo, hi = min(lo, ukf.sigmas_h.min()), max(hi, ukf.sigmas_h.max())
        xs.append(ukf.x.copy())
        ps.append(ukf.P.flatten(order="F"))
    assert -math.pi / 2 < lo and hi < math.pi, f"a bearing near the wrap: [{lo}, {hi}]"
    print(f"bearing: every measurement sigma point in [{lo:.3f}, {hi:.3f}] rad")
    return xs, ps


def main():
    import filterpy
    import numpy as np

    dump = run_ours()
    print(f"FilterPy {filterpy.__version__}, numpy {np.__version__}")
    worst = 0.0
    for name, run in [("growth", growth), ("bearing", bearing)]:
        d = dump[name]
        xs, ps = run(d)
        dx, dp = max_diff(d["x"], d["P"], xs, ps)
        scale = float(np.max(np.abs(np.array(d["P"]))))
        print(f"{name}: {len(xs)} steps, MerweScaledSigmaPoints(alpha={d['alpha']}, "
              f"beta={d['beta']}, kappa={d['kappa']}); max |dx| = {dx:.3e}, "
              f"max |dP| = {dp:.3e} (largest |P| entry {scale:.3e}); "
              f"final x ours {d['x'][-1][0]:.6f}, FilterPy {xs[-1][0]:.6f}")
        worst = max(worst, dx, dp)
    agree = worst <= TOLERANCE
    print(f"estimates and covariances agree to {TOLERANCE:g}:", "yes" if agree else "NO")
    print(f"ukf_max_abs_diff_vs_filterpy: {worst:.3e}")
    if not agree:
        sys.exit(1)


if __name__ == "__main__":
    if not in_venv():
        ensure_venv(__file__)
    main()
