#!/usr/bin/env python3
"""The radar-tracking EKF of Labbe's book (chapter 11) here and in FilterPy.

1. Simulates the book's aircraft (`RadarSim`: pos 0, vel 100 m/s, alt
   1000 m; each step the velocity and the altitude take a random change of
   sigma 0.1, then the position advances by vel*dt) with numpy's
   `default_rng(SEED)`, and its slant ranges with white noise of sigma 5 m
   (the filter's R; the book's `RadarSim` draws 0.05*pos*randn()), and
   writes them to a temporary JSON;
2. runs `cargo run --release -p kalman --example radar_tracking -- DATA OUT`
   on that data (the example's "book's" filter writes every step);
3. runs FilterPy's `ExtendedKalmanFilter` as the book does:
   `rk.update(array([z]), HJacobian_at, hx)`, record, `rk.predict()`;
4. compares every step's posterior state and covariance and asserts that
   the largest absolute difference is at most 1e-9 (absolute, in the
   state's and covariance's own units: metres, m/s, m^2, ...; the states
   are of order 1e3, so this is also a relative 1e-12 on them).

FilterPy's `predict_update(z, HJacobian, Hx)` is not the same filter: it
evaluates the Jacobian H at the state *before* its prediction and the
residual after it (filterpy 1.4.5, EKF.py), where `predict(); update()`
and this library take both at the predicted state. The script prints how
far `predict_update` is from `predict(); update()` on the same data, for
information.

The script makes its own virtual environment (`benches/.venv-filterpy`,
FilterPy and numpy from PyPI) and re-runs itself inside it.

Usage: python3 benches/filterpy_radar_compare.py [SEED] (default 0)
"""

import json
import math
import os
import subprocess
import sys
import tempfile

from filterpy_venv import ensure_venv, in_venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = 400  # the book's int(20/dt)
TOLERANCE = 1e-9


def simulate(np, seed, dt):
    """The book's RadarSim.get_range, called STEPS times, with 5 m range noise."""
    rng = np.random.default_rng(seed)
    pos, vel, alt = 0.0, 100.0, 1000.0
    start = [pos, vel, alt]
    z, truth = [], []
    for _ in range(STEPS):
        vel = vel + 0.1 * rng.standard_normal()
        alt = alt + 0.1 * rng.standard_normal()
        pos = pos + vel * dt
        z.append(math.sqrt(pos**2 + alt**2) + 5.0 * rng.standard_normal())
        truth.append([pos, vel, alt])
    return {"dt": dt, "start": start, "z": z, "truth": truth}


def run_ours(data):
    tmp = tempfile.mkdtemp(prefix="filterpy_radar_")
    data_path, out_path = os.path.join(tmp, "data.json"), os.path.join(tmp, "ours.json")
    with open(data_path, "w") as f:
        json.dump(data, f)  # repr of floats: round-trips exactly
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "kalman",
           "--example", "radar_tracking", "--", data_path, out_path]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    with open(out_path) as f:
        return json.load(f)


def main():
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 0
    import numpy as np
    from numpy import array, eye
    import filterpy
    from filterpy.common import Q_discrete_white_noise
    from filterpy.kalman import ExtendedKalmanFilter

    dt = 0.05
    data = simulate(np, seed, dt)
    ours = run_ours(data)

    # The book's functions and set-up (chapter 11, "Design the Measurement Model" on).
    def HJacobian_at(x):
        horiz_dist = x[0]
        altitude = x[2]
        denom = math.sqrt(horiz_dist**2 + altitude**2)
        return array([[horiz_dist / denom, 0., altitude / denom]])

    def hx(x):
        return (x[0]**2 + x[2]**2) ** 0.5

    def book_filter():
        pos, vel, alt = data["start"]
        rk = ExtendedKalmanFilter(dim_x=3, dim_z=1)
        rk.x = array([pos - 100, vel + 100, alt + 1000])
        rk.F = eye(3) + array([[0, 1, 0],
                               [0, 0, 0],
                               [0, 0, 0]]) * dt
        range_std = 5.  # meters
        rk.R = np.diag([range_std**2])
        rk.Q[0:2, 0:2] = Q_discrete_white_noise(2, dt=dt, var=0.1)
        rk.Q[2, 2] = 0.1
        rk.P *= 50
        return rk

    rk = book_filter()
    xs, ps = [], []
    for z in data["z"]:
        rk.update(array([z]), HJacobian_at, hx)
        xs.append(rk.x.copy())
        ps.append(rk.P.copy())
        rk.predict()
    xs, ps = np.array(xs), np.array(ps)

    x_rs = np.array(ours["x"])
    p_rs = np.array(ours["p"]).reshape(-1, 3, 3)
    if x_rs.shape != xs.shape or p_rs.shape != ps.shape:
        sys.exit(f"shapes differ: ours {x_rs.shape}, {p_rs.shape}; FilterPy {xs.shape}, {ps.shape}")
    d_x = float(np.max(np.abs(x_rs - xs)))
    d_p = float(np.max(np.abs(p_rs - ps)))
    worst = max(d_x, d_p)

    # For information: predict_update against predict(); update(), both from
    # the book's set-up predicted once (so both start from the same prior).
    a, b = book_filter(), book_filter()
    d_pu = 0.0
    for z in data["z"]:
        a.predict()
        a.update(array([z]), HJacobian_at, hx)
        b.predict_update(array([z]), HJacobian_at, hx)
        d_pu = max(d_pu, float(np.max(np.abs(a.x - b.x))))

    truth = np.array(data["truth"])[-1]
    print(f"FilterPy {filterpy.__version__}, numpy {np.__version__}; {STEPS} steps, seed {seed}")
    print(f"truth at the end:  {truth}")
    print(f"final estimate:    ours {x_rs[-1]}, FilterPy {xs[-1]}")
    print(f"max abs difference over every step: state {d_x:.3e}, covariance {d_p:.3e}")
    print(f"(FilterPy's predict_update vs its predict(); update(), same data: "
          f"{d_pu:.3e} in the state: H taken before the prediction)")
    if not worst <= TOLERANCE:
        sys.exit(f"the estimates differ by {worst:.3e} > {TOLERANCE}")
    print(f"radar_max_abs_diff_vs_filterpy: {worst:.3e}")


if __name__ == "__main__":
    if not in_venv():
        ensure_venv(__file__)
    main()
