#!/usr/bin/env python3
"""How well `conicity fleet` recovers a simulated fleet's wear drift.

Joins the fleet's trend table (``conicity fleet ... --out OUT``) with the
simulated truth (``truth.csv`` of ``conicity simulate-fleet``) on
(recording, wheelset) and prints, as Markdown:

- per-recording error: the share of recording-wheelsets within the band
  max(0.015, 8 % of the truth) (the real-wheels issue's bound) and within
  2 sigma, the median and 90th percentile of |error|;
- the drift: per wheelset, the slope of conicity against mileage fitted to
  the estimates and to the truth (least squares), and their ratio.

Only the standard library. Usage:
    python3 examples/fleet_study.py FLEET_DIR/truth.csv OUT/trend.csv
"""

import csv
import statistics
import sys


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def slope(xs, ys):
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def main(truth_path, trend_path):
    truth = {(r["recording"], r["wheelset"]): r for r in read(truth_path)}
    trend = read(trend_path)
    rows, failed, undetermined = [], 0, 0
    for t in trend:
        key = (t["recording"], t["wheelset"])
        if t["error"]:
            failed += 1
            continue
        if not t["conicity"]:
            undetermined += 1
            continue
        tr = truth[key]
        rows.append(
            dict(
                wheelset_id=(t["vehicle"], t["bogie"], t["wheelset"]),
                mileage=float(tr["mileage_km"]),
                true=float(tr["tan_gamma_e_3mm_true"]),
                est=float(t["conicity"]),
                std=float(t["conicity_std"]) if t["conicity_std"] else float("nan"),
                flagged=float(t["nis_flagged_fraction"]),
            )
        )
    n = len(rows)
    err = [abs(r["est"] - r["true"]) for r in rows]
    within_band = sum(e <= max(0.015, 0.08 * r["true"]) for e, r in zip(err, rows))
    within_2s = sum(e <= 2 * r["std"] for e, r in zip(err, rows))
    print(f"recording-wheelsets: {len(trend)} ({failed} failed, {undetermined} not determined, {n} compared)")
    print()
    print("| | value |")
    print("|---|---|")
    print(f"| true tanγe(3 mm) range | {min(r['true'] for r in rows):.3f} … {max(r['true'] for r in rows):.3f} |")
    print(f"| within max(0.015, 8 %) | {within_band}/{n} ({100 * within_band / n:.0f} %) |")
    print(f"| within 2σ | {within_2s}/{n} ({100 * within_2s / n:.0f} %) |")
    print(f"| median |error| | {statistics.median(err):.4f} |")
    print(f"| 90th percentile |error| | {sorted(err)[int(0.9 * (n - 1))]:.4f} |")
    print(f"| median σ | {statistics.median(r['std'] for r in rows):.4f} |")
    print(f"| NIS-flagged fraction, median | {statistics.median(r['flagged'] for r in rows):.3f} |")
    by = {}
    for r in rows:
        by.setdefault(r["wheelset_id"], []).append(r)
    ratios = []
    for rs in by.values():
        if len(rs) < 3:
            continue
        ms = [r["mileage"] for r in rs]
        st, se = slope(ms, [r["true"] for r in rs]), slope(ms, [r["est"] for r in rs])
        if st > 0:
            ratios.append(se / st)
    if ratios:
        q = sorted(ratios)
        print(f"| drift: estimated / true slope per wheelset, median (10–90 %) | {statistics.median(q):.2f} ({q[int(0.1 * (len(q) - 1))]:.2f} … {q[int(0.9 * (len(q) - 1))]:.2f}), {len(q)} wheelsets |")
    all_slope_t = slope([r["mileage"] for r in rows], [r["true"] for r in rows])
    all_slope_e = slope([r["mileage"] for r in rows], [r["est"] for r in rows])
    print(f"| drift: fleet-wide slope, estimated / true (per 10 000 km) | {1e4 * all_slope_e:.4f} / {1e4 * all_slope_t:.4f} |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
