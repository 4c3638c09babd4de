#!/usr/bin/env python3
"""Issue 21's study of service-like recordings (docs/results.md, "Service-like
recordings"): `conicity simulate` then `conicity estimate` end to end on
S1002/60E1 1:40 profile contact, corrected ERRI low, the recorded track
geometry, 90 s, with one disturbance at a time and all together.

    cargo build --release
    python3 examples/service_like_study.py run OUT.jsonl CASES SEED...
    python3 examples/service_like_study.py table ON.jsonl [OFF.jsonl]

CASES is a comma-separated list of clean, speed, abias, abias2, gbias,
offset, noise2, noise05, all (a case may join several with "+"). The
binary is $BIN (default target/release/conicity); $EST_CONFIG, if set, is
written to the estimate's --config file ("\\n" for newlines); $JOBS runs
that many in parallel (default 2). One JSON line per run is appended to
OUT: each wheelset's truth, estimate, σ, whether within issue 17's band
max(0.015, 8 %) and within 2σ, the fraction of steps flagged by the NIS
test, the offset applied and the estimated sensor biases.
"""
import collections, csv, json, os, shutil, statistics, subprocess, sys, tempfile
from concurrent.futures import ThreadPoolExecutor
BASE = """name = "rr"
speed_kmh = {speed}
seed = {seed}
duration_s = 90.0
[[track.segments]]
type = "tangent"
length_m = 6500.0
[track.irregularity]
level = "low"
min_wavelength_m = 3.0
max_wavelength_m = 150.0
[contact]
model = "profile"
wheel = "s1002"
rail = "60e1"
inclination = 40.0
gauge_mm = 1435.0
"""
SPEED = """[[speed]]
length_m = 1700.0
end_speed_kmh = 250.0
[[speed]]
length_m = 3000.0
end_speed_kmh = 120.0
"""
def scenario(case, seed):
    parts = dict(speed=False, abias=False, abias2=False, gbias=False, offset=False, noise=1.0)
    for c in case.split("+"):
        if c == "speed": parts["speed"] = True
        elif c == "abias": parts["abias"] = True
        elif c == "gbias": parts["gbias"] = True
        elif c == "offset": parts["offset"] = True
        elif c == "noise2": parts["noise"] = 2.0
        elif c == "noise05": parts["noise"] = 0.5
        elif c == "clean": pass
        elif c == "abias2": parts["abias2"] = True
        elif c == "all": parts.update(speed=True, abias=True, gbias=True, offset=True, noise=2.0)
        else: raise SystemExit("unknown case " + c)
    t = BASE.format(speed=160.0 if parts["speed"] else 250.0, seed=seed)
    if parts["speed"]: t += SPEED
    t += "[sensors]\naccel_noise_mps2 = %g\ngyro_noise_radps = %g\n" % (0.1 * parts["noise"], 1e-3 * parts["noise"])
    if parts["abias"]: t += "accel_bias_mps2 = [0.05, -0.05, 0.05]\n"
    if parts["abias2"]: t += "accel_bias_mps2 = [0.1, -0.1, 0.05]\n"
    if parts["gbias"]: t += "gyro_bias_radps = 2e-4\n"
    if parts["offset"]: t += "[recording]\noffset_m = 1.5\n"
    return t
def run(job):
    case, seed = job
    d = tempfile.mkdtemp(prefix="rr")
    try:
        open(f"{d}/s.toml", "w").write(scenario(case, seed))
        subprocess.run([BIN, "simulate", f"{d}/s.toml", "--out", f"{d}/sim"], check=True, capture_output=True)
        extra = []
        if os.environ.get("EST_CONFIG"):
            open(f"{d}/c.toml", "w").write(os.environ["EST_CONFIG"].replace("\\n", "\n"))
            extra = ["--config", f"{d}/c.toml"]
        o = subprocess.run([BIN, "estimate", "--measurements", f"{d}/sim/measurements.csv", "--track-geometry",
                            f"{d}/sim/track_geometry_recorded.csv", "--out", f"{d}/e.csv", "--summary", f"{d}/j.json"] + extra,
                           capture_output=True, text=True)
        if o.returncode != 0:
            return dict(case=case, seed=seed, error=o.stderr.strip())
        j = json.load(open(f"{d}/j.json"))
        with open(f"{d}/sim/truth.csv") as f:
            r = csv.DictReader(f); row = next(r)
        text = o.stdout + o.stderr
        flagged = int(text.split("flagged divergence on ")[1].split()[0])
        w = []
        for i in range(2):
            truth = float(row[f"tan_gamma_e_3mm_true_{i+1}"])
            ws = j["wheelsets"][i]
            est = ws["tan_gamma_e_3mm"]; sd = ws["tan_gamma_e_3mm_std"]
            est = float("nan") if est is None else est; sd = float("nan") if sd is None else sd
            w.append(dict(truth=truth, est=est, sd=sd, within=abs(est - truth) <= max(0.015, 0.08 * truth),
                          covered=abs(est - truth) <= 2 * sd, note=ws.get("note")))
        offs = [l for l in text.splitlines() if "offset" in l]
        return dict(case=case, seed=seed, w=w, flagged=flagged / 90000.0, offset=offs,
                    bias=j.get("sensor_bias"), record_offset_m=j.get("record_offset_m"))
    finally:
        shutil.rmtree(d, ignore_errors=True)

def run_study(out, cases, seeds):
    jobs = [(c, s) for c in cases for s in seeds]
    with ThreadPoolExecutor(int(os.environ.get("JOBS", "2"))) as ex, open(out, "a") as f:
        for r in ex.map(run, jobs):
            f.write(json.dumps(r) + "\n")
            f.flush()

def load(p):
    by = collections.defaultdict(list)
    for l in open(p):
        r = json.loads(l); by[r["case"]].append(r)
    return by
def print_table(on, off):
    names = {"speed": "speed 160 → 250 → 120 km/h", "abias": "accelerometer biases [0.05, −0.05, 0.05] m/s²",
             "abias2": "accelerometer biases [0.1, −0.1, 0.05] m/s²", "gbias": "gyro bias 2·10⁻⁴ rad/s", "offset": "record offset 1.5 m (searched)", "noise2": "sensor noise 2×",
             "noise05": "sensor noise 0.5×", "clean": "none (fault-free)", "all": "all together (noise 2×)"}
    print("| disturbance | sensor_bias | within band lead / trail | 2σ covers lead / trail | median abs. error lead / trail | seeds with NIS flagged ≥ 10 % |")
    print("|---|---|---|---|---|---|")
    for c in ["speed", "abias", "abias2", "gbias", "offset", "noise2", "noise05", "clean", "all"]:
        for tag, by in [("true", on), ("false", off)]:
            if by is None: continue
            rs = [r for r in by.get(c, []) if "w" in r]
            if not rs: continue
            n = len(rs)
            f = lambda k, i: sum(r["w"][i][k] for r in rs)
            def med(i):
                e = [abs(r["w"][i]["est"] - r["w"][i]["truth"]) / r["w"][i]["truth"] * 100 for r in rs]
                e = [x if x == x else float("inf") for x in e]
                return statistics.median(e)
            print(f"| {names[c] if tag=='true' else ''} | {tag} | {f('within',0)}/{n} / {f('within',1)}/{n} | {f('covered',0)}/{n} / {f('covered',1)}/{n} | {med(0):.1f} / {med(1):.1f} % | {sum(r['flagged']>=0.1 for r in rs)} |")


if __name__ == "__main__":
    BIN = os.environ.get("BIN", "target/release/conicity")
    if len(sys.argv) >= 5 and sys.argv[1] == "run":
        run_study(sys.argv[2], sys.argv[3].split(","), [int(s) for s in sys.argv[4:]])
    elif len(sys.argv) in (3, 4) and sys.argv[1] == "table":
        print_table(load(sys.argv[2]), load(sys.argv[3]) if len(sys.argv) == 4 else None)
    else:
        sys.exit(__doc__)
