#!/usr/bin/env python3
"""Side-by-side: the rail dual EKF of this project against FilterPy.

Runs, in one go and on identical data:

1. `cargo run --release -p models-rail --example filterpy_dump`: the
   16-state, 2-parameter, 4-sensor dual EKF of the conicity estimator
   (exact track geometry, RK4, constant conicity, Joseph form, bounds) on
   3 s of simulated sensor data; it writes the model, the configuration,
   the data, its estimates at every step and its per-step time to JSON;
2. the same dual EKF written the way a FilterPy user would: two
   `filterpy.kalman.ExtendedKalmanFilter` objects (the state filter and the
   parameter filter, FilterPy has no dual EKF) on one shared innovation,
   FilterPy's own Joseph-form `update` with `inv(S)`, and the model in
   numpy (the RK4 map, its exact Jacobian as the Taylor polynomial of hA,
   the parameter Jacobian by the RK4 stage recursion);
3. checks that both give the same estimates to 1e-9 (relative to the
   largest magnitude of each estimate over the run) at every step, prints
   both per-step medians (median of 100-step batches), and ends with
   `ratio_filterpy_over_ours: X`.

The script makes its own virtual environment (`benches/.venv-filterpy`,
FilterPy and numpy from PyPI) and re-runs itself inside it, so a fresh
clone needs only Python 3 with `venv`, and cargo.

Usage: python3 benches/filterpy_compare.py [static|recurrent]
"""

import json
import os
import subprocess
import sys
import tempfile
import time

from filterpy_venv import ensure_venv, in_venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_ours(mode):
    out = os.path.join(tempfile.mkdtemp(prefix="filterpy_compare_"), "dump.json")
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "models-rail",
           "--example", "filterpy_dump", "--", out, mode]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    with open(out) as f:
        return json.load(f)


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "static"
    if mode not in ("static", "recurrent"):
        sys.exit(f"unknown mode {mode!r} (static or recurrent)")
    import numpy as np
    from filterpy.kalman import ExtendedKalmanFilter
    import filterpy

    d = run_ours(mode)
    n, dt = d["n"], d["dt"]
    a0 = np.array(d["a0"])
    lam = [(int(i), int(j), int(p), c) for i, j, p, c in d["lambda_entries"]]
    gain = d["gain"]
    dpsiw, yw = d["dpsiw"], d["yw"]
    H = np.array(d["h"])
    ys = np.array(d["y"])
    us = np.array(d["u"])
    lo, hi = d["bounds"]

    def a_of(theta):
        a = a0.copy()
        for i, j, p, c in lam:
            a[i, j] += c * theta[p]
        return a

    def deriv(x, theta, u, a):
        # ẋ = A(λ) x + g λ_i u_i at the wheelset yaw rows (exact alignment).
        dx = a @ x
        for i in range(2):
            dx[dpsiw[i]] += gain * theta[i] * u[i]
        return dx

    def rk4(x, theta, u, a):
        k1 = deriv(x, theta, u, a)
        k2 = deriv(x + 0.5 * dt * k1, theta, u, a)
        k3 = deriv(x + 0.5 * dt * k2, theta, u, a)
        k4 = deriv(x + dt * k3, theta, u, a)
        return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), (k1, k2, k3)

    eye = np.eye(n)

    def jacobian(a):
        # The exact Jacobian of one RK4 step of a linear system:
        # I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24, by Horner.
        m = eye + 0.25 * dt * a
        m = eye + (dt / 3.0) * (m @ a)
        m = eye + 0.5 * dt * (m @ a)
        return eye + dt * (m @ a)

    def param_jacobian(x, theta, u, a, ks):
        # ∂x'/∂θ through the RK4 stages: G_s = c_s h A G_{s−1} + ∂f_c/∂θ(x_s).
        c = [0.5 * dt, 0.5 * dt, dt]
        w = [1.0, 2.0, 2.0, 1.0]
        total = np.zeros((n, 2))
        g_prev = None
        for s in range(4):
            xs = x if s == 0 else x + c[s - 1] * ks[s - 1]
            b = np.zeros((n, 2))
            for i in range(2):
                b[dpsiw[i], i] = -gain * (xs[yw[i]] - u[i])
            g = b if s == 0 else c[s - 1] * (a @ g_prev) + b
            total += w[s] * g
            g_prev = g
        return dt / 6.0 * total

    class StateFilter(ExtendedKalmanFilter):
        """FilterPy's EKF with the RK4 map as its state prediction."""

        def predict_x(self, u=0):
            self.x, self.stages = rk4(self.x, self.theta, self.u, self.A)

    R = np.diag(d["r"])
    sf = StateFilter(dim_x=n, dim_z=4)
    sf.x = np.array(d["x0"], dtype=float)
    sf.P = np.diag(d["p_x0"])
    sf.Q = np.diag(d["q_x"])
    sf.R = R
    pf = ExtendedKalmanFilter(dim_x=2, dim_z=4)
    pf.x = np.array(d["theta0"], dtype=float)
    pf.P = np.diag(d["p_theta0"])
    pf.Q = np.diag(d["q_theta"])
    pf.R = R
    pf.F = np.eye(2)  # constant conicity (paper Eq. 33)
    W = np.zeros((n, 2))
    recurrent = d["mode"] == "recurrent"

    def step(y, u):
        nonlocal W
        theta = pf.x.copy()
        # Parameter prediction (Eqs. 19–20), clamped to the bounds.
        pf.predict()
        pf.x = np.clip(pf.x, lo, hi)
        # State prediction at the previous parameters (Eqs. 21–22, 29).
        a = a_of(theta)
        x_prev = sf.x.copy()
        sf.theta, sf.u, sf.A = theta, u, a
        sf.F = jacobian(a)
        sf.predict()
        # (The RK4 stages of the prediction, reused: not evaluated twice.)
        f_theta = param_jacobian(x_prev, theta, u, a, sf.stages)
        w_prior = sf.F @ W + f_theta if recurrent else f_theta
        # Shared innovation at (x⁻, θ⁻); H constant, ∂h/∂θ = 0.
        x_prior = sf.x.copy()
        yhat = H @ x_prior
        sf.update(y, HJacobian=lambda x: H, Hx=lambda x: H @ x)
        h_theta = H @ w_prior
        pf.update(y, HJacobian=lambda t: h_theta, Hx=lambda t: yhat)
        pf.x = np.clip(pf.x, lo, hi)
        if recurrent:
            W = w_prior - sf.K @ (H @ w_prior)

    # One pass for the estimates, compared at every step.
    theta_py, x_py = [], []
    for y, u in zip(ys, us):
        step(y, u)
        theta_py.append(pf.x.copy())
        x_py.append(sf.x.copy())
    theta_py, x_py = np.array(theta_py), np.array(x_py)
    theta_rs, x_rs = np.array(d["theta"]), np.array(d["x"])
    d_theta = np.max(np.abs(theta_py - theta_rs)) / np.max(np.abs(theta_rs))
    d_x = np.max(np.abs(x_py - x_rs)) / np.max(np.abs(x_rs))
    print(f"FilterPy {filterpy.__version__}, numpy {np.__version__}; "
          f"{len(ys)} steps, {d['mode']} H_theta")
    print(f"final conicity: ours {theta_rs[-1]}, FilterPy {theta_py[-1]}")
    print(f"max relative difference over the run: theta {d_theta:.2e}, x {d_x:.2e}")
    agree = d_theta <= 1e-9 and d_x <= 1e-9
    print("estimates agree to 1e-9:", "yes" if agree else "NO")

    # Timing: medians of 100-step batches, repeated passes.
    batches = []
    for _ in range(2):
        for k in range(0, len(ys), 100):
            t0 = time.perf_counter()
            for y, u in zip(ys[k:k + 100], us[k:k + 100]):
                step(y, u)
            batches.append((time.perf_counter() - t0) / len(ys[k:k + 100]))
    py_ns = float(np.median(batches)) * 1e9
    ours_ns = d["ours_ns_per_step"]
    print(f"per-step median: FilterPy {py_ns / 1e3:.1f} us, "
          f"ours {ours_ns:.0f} ns (SIMD level {d['ours_simd_level']})")
    if not agree:
        sys.exit("the estimates do not agree to 1e-9")
    print(f"ratio_filterpy_over_ours: {py_ns / ours_ns:.1f}")


if __name__ == "__main__":
    if not in_venv():
        ensure_venv(__file__)
    main()
