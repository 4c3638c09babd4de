//! What makes a simulated run look like measured service data (issue 21):
//! a speed profile (`[[speed]]`), sensor biases (`[sensors]`) and a track
//! record whose distances are in error (`[recording] offset_m`,
//! `scale_error`). Each check has its own truth: the closed form written
//! out here again, a numerical integration, brute-force maxima, the design
//! values of the layout, the files of the simulator before these existed.

use std::path::{Path, PathBuf};

use models_rail::RailError;
use models_rail::simulator::{
    Sample, Scenario, Simulator, SpeedProfile, SpeedSegment, simulate_to_dir,
};
use models_rail::vehicle::State;
use proptest::prelude::*;

// ------------------------------------------------------------ helpers

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!(
            "simulator-recording-effects-{tag}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(s: &Scenario) -> Vec<Sample> {
    Simulator::new(s)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

/// A CSV file as its header and rows of numbers (NaN for an empty field).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| {
            rec.unwrap()
                .iter()
                .map(|f| f.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// FNV-1a, 64 bit (as in simulator_uncertainty.rs).
fn fnv(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The first `n` columns of a CSV file.
fn first_columns(path: &Path, n: usize) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(n).collect::<Vec<_>>().join(",") + "\n")
        .collect()
}

// ------------------------------------------------ the profile, written again

/// `(length_m, end_speed_mps)` segments from `v0` at `s0`: speed linear in
/// distance (the issue's definition), v(s).
fn speed_of_distance(s0: f64, v0: f64, segs: &[(f64, f64)], s: f64) -> f64 {
    let (mut sk, mut vk) = (s0, v0);
    for &(l, v1) in segs {
        if s < sk + l {
            return vk + (v1 - vk) * (s - sk).max(0.0) / l;
        }
        sk += l;
        vk = v1;
    }
    vk
}

/// The closed form of the issue, s − s_k = (v_k/a)(e^{a τ} − 1), with plain
/// `exp` and `ln` (the library uses `expm1` and `ln_1p`): (s(t), v(t)).
fn closed_form(s0: f64, v0: f64, segs: &[(f64, f64)], t: f64) -> (f64, f64) {
    let (mut tk, mut sk, mut vk) = (0.0, s0, v0);
    for &(l, v1) in segs {
        let a = (v1 - vk) / l;
        let tau_end = if a == 0.0 { l / vk } else { (v1 / vk).ln() / a };
        if t < tk + tau_end {
            let tau = t - tk;
            return if a == 0.0 {
                (sk + vk * tau, vk)
            } else {
                (sk + vk / a * ((a * tau).exp() - 1.0), vk * (a * tau).exp())
            };
        }
        tk += tau_end;
        sk += l;
        vk = v1;
    }
    (sk + vk * (t - tk), vk)
}

/// 160 km/h → 250 km/h over 1700 m (30.35 s), → 120 km/h over 3000 m
/// (60.98 s): 91.3 s of profile; the runs below last 90 s, on a layout with
/// a left-hand arc R 2850 m, cant 160 mm, from 1050 m to 3450 m.
const SERVICE: &str = r#"
name = "service-160-250-120"
speed_kmh = 160.0
seed = 11
duration_s = 90.0

[[speed]]
length_m = 1700
end_speed_kmh = 250

[[speed]]
length_m = 3000
end_speed_kmh = 120

[[track.segments]]
type = "tangent"
length_m = 800.0

[[track.segments]]
type = "transition"
length_m = 250.0
end_radius_m = 2850.0
end_direction = "left"
end_cant_mm = 160.0

[[track.segments]]
type = "arc"
length_m = 2400.0
radius_m = 2850.0
direction = "left"
cant_mm = 160.0

[[track.segments]]
type = "transition"
length_m = 250.0

[[track.segments]]
type = "tangent"
length_m = 1300.0

[contact]
model = "linear"
conicity = 0.178
"#;

const SERVICE_SEGMENTS: [(f64, f64); 2] = [(1700.0, 250.0 / 3.6), (3000.0, 120.0 / 3.6)];
const SERVICE_V0: f64 = 160.0 / 3.6;

fn service() -> Scenario {
    Scenario::from_toml_str(SERVICE, "service.toml").unwrap()
}

// ------------------------------------------------------------ speed profile

#[test]
fn profile_distance_is_the_closed_form_and_a_numerical_integration() {
    let s = service();
    assert_eq!(
        s.speed,
        SERVICE_SEGMENTS.map(|(l, v)| SpeedSegment {
            length_m: l,
            end_speed_mps: v
        })
    );
    let p = s.speed_profile().unwrap();
    let v_of_s = |x: f64| speed_of_distance(0.0, SERVICE_V0, &SERVICE_SEGMENTS, x);
    // RK4 on ds/dt = v(s), 1 ms steps (the kinks at 1700 and 4700 m cost a
    // few 1e-7 m), compared every second up to 96 s (past the profile).
    let h = 1e-3;
    let mut x = 0.0;
    let mut worst_integration: f64 = 0.0;
    let mut worst_closed: f64 = 0.0;
    for k in 0..=96_000 {
        let t = k as f64 * h;
        if k % 1000 == 0 {
            let got = s.bogie_distance_m(t);
            assert_eq!(got, p.distance_m(t));
            let (want, v_want) = closed_form(0.0, SERVICE_V0, &SERVICE_SEGMENTS, t);
            worst_closed = worst_closed.max((got - want).abs() / want.max(1.0));
            worst_integration = worst_integration.max((got - x).abs());
            assert!(
                (p.speed_mps(t) - v_want).abs() < 1e-9,
                "speed at {t} s: {} vs {v_want}",
                p.speed_mps(t)
            );
            assert!(
                (p.speed_mps(t) - v_of_s(got)).abs() < 1e-9,
                "v(s(t)) at {t} s"
            );
            assert!(
                (p.time_at_distance_s(got) - t).abs() < 1e-9,
                "t(s(t)) at {t} s"
            );
        }
        let k1 = v_of_s(x);
        let k2 = v_of_s(x + 0.5 * h * k1);
        let k3 = v_of_s(x + 0.5 * h * k2);
        let k4 = v_of_s(x + h * k3);
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    assert!(
        worst_closed < 1e-12,
        "closed form: relative {worst_closed:e}"
    );
    assert!(
        worst_integration < 1e-5,
        "integration: {worst_integration:e} m"
    );
    // The profile's own numbers: 30.35 s, then 60.98 s; 91.3 s in all.
    let t1 = p.time_at_distance_s(1700.0);
    let t2 = p.time_at_distance_s(4700.0);
    assert!((t1 - 30.347).abs() < 1e-3, "{t1}");
    assert!((t2 - t1 - 60.976).abs() < 1e-3, "{}", t2 - t1);
    assert_eq!(p.change_times_s().len(), 2);
    // Without duration_s: until the bogie leaves the 5000 m layout.
    let open =
        Scenario::from_toml_str(&SERVICE.replace("duration_s = 90.0", ""), "service.toml").unwrap();
    let want = t2 + 300.0 / (120.0 / 3.6);
    assert!((open.duration_s - want).abs() < 1e-9, "{}", open.duration_s);
}

/// Mean of `f` over the samples of `xs`.
fn mean(xs: &[&Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    xs.iter().map(|x| f(x)).sum::<f64>() / xs.len() as f64
}

#[test]
fn service_profile_on_linear_contact_reads_the_instantaneous_speed() {
    let s = service();
    let dir = TempDir::new("service");
    let files = simulate_to_dir(&s, dir.path()).unwrap();
    assert_eq!(files.samples, 90_001);
    let (mh, m) = read_csv(&files.measurements);
    let (th, t) = read_csv(&files.truth);
    assert_eq!(&mh[5..], ["distance_m", "speed_mps"]);
    assert_eq!(th.last().unwrap(), "speed_mps");
    let (md, mv) = (column(&mh, "distance_m"), column(&mh, "speed_mps"));
    let tv = column(&th, "speed_mps");
    let mut speeds = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, (row, truth)) in m.iter().zip(&t).enumerate() {
        let time = row[0];
        let (s_want, v_want) = closed_form(0.0, SERVICE_V0, &SERVICE_SEGMENTS, time);
        assert!(
            (row[md] - s_want).abs() < 1e-9 * s_want.max(1.0),
            "distance, row {k}"
        );
        let v = speed_of_distance(0.0, SERVICE_V0, &SERVICE_SEGMENTS, row[md]);
        assert!((row[mv] - v).abs() < 1e-9, "speed_mps vs v(s), row {k}");
        assert!(
            (row[mv] - v_want).abs() < 1e-9,
            "speed_mps vs v(t), row {k}"
        );
        assert_eq!(
            truth[tv].to_bits(),
            row[mv].to_bits(),
            "truth vs measurement"
        );
        speeds = (speeds.0.min(row[mv]), speeds.1.max(row[mv]));
    }
    assert!((speeds.1 - 250.0 / 3.6).abs() < 1e-3, "{speeds:?}");
    assert!(
        speeds.0 < 130.0 / 3.6 && speeds.0 >= 120.0 / 3.6,
        "{speeds:?}"
    );

    // In the steady arc (bogie 1150–3350 m, clear of the transitions by more
    // than the wheelbase), over 0.5 s windows: the gyro reads −v(t) κ and the
    // bogie accelerometer −(v(t)² κ − g φ), within 4σ/√n of the noise (and a
    // small allowance for the slow quasi-static drift as the speed changes).
    let samples = run(&s);
    let kappa = 1.0 / 2850.0;
    let phi = (160.0_f64 / 1500.0).asin();
    let g = s.vehicle.g_mps2;
    let arc: Vec<&Sample> = samples
        .iter()
        .filter(|x| (1150.0..3350.0).contains(&x.distance_m))
        .collect();
    let mut windows = 0;
    let mut v_range = (f64::INFINITY, f64::NEG_INFINITY);
    for w in arc.chunks(500).filter(|w| w.len() == 500) {
        let n = w.len() as f64;
        let v = |x: &Sample| closed_form(0.0, SERVICE_V0, &SERVICE_SEGMENTS, x.time_s).1;
        let gyro = mean(w, |x| x.measurement.gyro_bogie_radps);
        let want = mean(w, |x| -v(x) * kappa);
        let tol = 4.0 * s.sensors.gyro_noise_radps / n.sqrt() + 2e-5;
        assert!((gyro - want).abs() < tol, "gyro {gyro} vs −vκ {want}");
        let acc = mean(w, |x| x.measurement.accel_bogie_mps2);
        let want = mean(w, |x| -(v(x) * v(x) * kappa - g * phi));
        let tol = 4.0 * s.sensors.accel_noise_mps2 / n.sqrt() + 2e-3;
        assert!(
            (acc - want).abs() < tol,
            "bogie accelerometer {acc} vs {want}"
        );
        for x in w {
            v_range = (v_range.0.min(v(x)), v_range.1.max(v(x)));
        }
        windows += 1;
    }
    assert!(windows > 50, "{windows}");
    // The speed really varies there (so a constant v would fail above:
    // −Δv κ > 5e-3 rad/s, 28 σ/√n).
    assert!(v_range.1 - v_range.0 > 15.0, "{v_range:?}");
}

/// The running maximum of |y_w − y_irr| over the samples of the last
/// `window_m` metres of bogie travel, by brute force.
fn brute_amplitude(samples: &[Sample], i: usize, k: usize, window_m: f64) -> f64 {
    let y = State::ALL[4 * i + 1].index();
    let dk = samples[k].distance_m;
    samples[..=k]
        .iter()
        .rev()
        .take_while(|x| x.distance_m + window_m > dk)
        .map(|x| (x.truth.state[y] - x.truth.alignment_m[i]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn service_profile_with_erri_low_runs_on_linear_and_profile_contact() {
    let erri = "\n[track.irregularity]\nlevel = \"low\"\n";
    let linear = Scenario::from_toml_str(&(SERVICE.to_owned() + erri), "service.toml").unwrap();
    let profile_text = SERVICE.replace(
        "[contact]\nmodel = \"linear\"\nconicity = 0.178\n",
        "[contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40.0\n",
    ) + erri;
    let profile = Scenario::from_toml_str(&profile_text, "service.toml").unwrap();
    assert_eq!(profile.contact.model_name(), "profile");
    for s in [&linear, &profile] {
        let samples = run(s);
        assert_eq!(samples.len(), 90_001);
        let (lo, hi) = (120.0 / 3.6 - 1e-9, 250.0 / 3.6 + 1e-9);
        for w in samples.windows(2) {
            assert!(w[1].distance_m > w[0].distance_m);
            assert!((lo..=hi).contains(&w[1].speed_mps));
        }
        for x in &samples {
            assert!(x.truth.state.iter().all(|v| v.is_finite()));
            let y_rel = x.truth.state[State::YW1.index()] - x.truth.alignment_m[0];
            assert!(
                y_rel.abs() < 0.05,
                "{} at {} s",
                s.contact.model_name(),
                x.time_s
            );
        }
        // The amplitude window follows the distance (20 m of travel: 450
        // samples at 160 km/h, 288 at 250, 600 at 120).
        let window = s.simulation.amplitude_window_m;
        for k in (0..samples.len()).step_by(997) {
            for i in 0..2 {
                assert_eq!(
                    samples[k].truth.amplitude_m[i],
                    brute_amplitude(&samples, i, k, window),
                    "{} wheelset {i} at sample {k}",
                    s.contact.model_name()
                );
            }
        }
    }
}

#[test]
fn constant_speed_is_the_run_of_before_bit_for_bit() {
    // FNV-1a of the files the simulator wrote before speed profiles, biases
    // and record offsets existed (commit 235d9bd): the measurement CSV's
    // first 6 columns, the truth CSV's first 30, the whole record.
    const PROFILE_ERRI: &str = r#"
name = "prof-erri"
speed_kmh = 200.0
seed = 7
duration_s = 3.0
[[track.segments]]
type = "tangent"
length_m = 300.0
[track.irregularity]
level = "low"
[contact]
model = "profile"
[sensors]
accel_noise_mps2 = 0.0
gyro_noise_radps = 0.0
[simulation]
amplitude_window_m = 7.3
"#;
    let tangent = {
        let mut s = Scenario::paper("tangent-1in40").unwrap();
        s.duration_s = 4.0;
        s
    };
    let curves = {
        let mut s = Scenario::paper("curves-s1002-1in40").unwrap();
        s.duration_s = 3.0;
        s.start_distance_m = 450.0;
        s
    };
    let prof = Scenario::from_toml_str(PROFILE_ERRI, "prof-erri.toml").unwrap();
    let cases: [(&str, Scenario, [u64; 3]); 3] = [
        (
            "tangent-1in40 4 s",
            tangent,
            [
                0x1c76_527b_3ef0_5422,
                0x47c3_7364_1113_529d,
                0x04d0_83c7_ca58_e5d2,
            ],
        ),
        (
            "curves-s1002-1in40 from 450 m, 3 s",
            curves,
            [
                0xd800_9574_2b0a_072b,
                0x9ee9_4940_371d_91a2,
                0x7817_ae4a_49c1_64fd,
            ],
        ),
        (
            "S1002/60E1 on ERRI low, no noise",
            prof,
            [
                0xc148_7acb_2d65_3eaa,
                0x0dda_54ba_c957_944f,
                0xcee0_ca81_8376_1785,
            ],
        ),
    ];
    let dir = TempDir::new("before");
    for (k, (name, s, want)) in cases.into_iter().enumerate() {
        // As it is, and with a [[speed]] segment that keeps the speed.
        let mut kept = s.clone();
        kept.speed = vec![SpeedSegment {
            length_m: 37.0,
            end_speed_mps: s.speed_mps,
        }];
        for (variant, sc) in [("as is", &s), ("speed kept", &kept)] {
            let out = dir.path().join(format!("{k}-{variant}"));
            let files = simulate_to_dir(sc, &out).unwrap();
            let got = [
                fnv(first_columns(&files.measurements, 6).as_bytes()),
                fnv(first_columns(&files.truth, 30).as_bytes()),
                fnv(&std::fs::read(&files.track_geometry_recorded).unwrap()),
            ];
            assert_eq!(got, want, "{name} ({variant})");
        }
        // And the speed column is the constant speed.
        let (h, rows) = read_csv(&dir.path().join(format!("{k}-as is/measurements.csv")));
        let c = column(&h, "speed_mps");
        assert!(rows.iter().all(|r| r[c] == s.speed_mps), "{name}");
    }
    // The same through a scenario file's [[speed]] table.
    let text = PROFILE_ERRI.to_owned() + "[[speed]]\nlength_m = 50\nend_speed_kmh = 200.0\n";
    let kept = Scenario::from_toml_str(&text, "prof-erri.toml").unwrap();
    assert_eq!(kept.speed.len(), 1);
    let a = run(&kept);
    let b = run(&Scenario::from_toml_str(PROFILE_ERRI, "prof-erri.toml").unwrap());
    assert_eq!(a, b);
}

// ------------------------------------------------------------ sensor bias

#[test]
fn sensor_bias_is_in_the_readings_and_not_in_the_truth() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 20.0;
    let plain = run(&s);
    let bias = [0.05, -0.03, 0.02];
    let gyro_bias = 2e-3;
    s.sensors.accel_bias_mps2 = bias;
    s.sensors.gyro_bias_radps = gyro_bias;
    let biased = run(&s);
    let n = biased.len() as f64;
    let (sa, sg) = (s.sensors.accel_noise_mps2, s.sensors.gyro_noise_radps);
    // [w1, w2, gyro, bogie]: measured − clean, mean within 4σ/√n of the bias.
    let want = [bias[0], bias[1], gyro_bias, bias[2]];
    let sigma = [sa, sa, sg, sa];
    for c in 0..4 {
        let m = biased
            .iter()
            .map(|x| x.measurement.to_array()[c] - x.truth.measurement_clean.to_array()[c])
            .sum::<f64>()
            / n;
        assert!(
            (m - want[c]).abs() < 4.0 * sigma[c] / n.sqrt(),
            "channel {c}: {m} vs {}",
            want[c]
        );
        // Without the bias the same noise averages to zero: the bias is
        // what moved it.
        let m0 = plain
            .iter()
            .map(|x| x.measurement.to_array()[c] - x.truth.measurement_clean.to_array()[c])
            .sum::<f64>()
            / n;
        assert!(
            m0.abs() < 4.0 * sigma[c] / n.sqrt(),
            "channel {c} unbiased: {m0}"
        );
    }
    // The truth (and the physical readings in it) are unchanged, bit for bit.
    for (a, b) in plain.iter().zip(&biased) {
        assert_eq!(a.truth, b.truth);
        assert_eq!(a.distance_m, b.distance_m);
    }
}

#[test]
fn sensor_bias_drift_grows_linearly_in_time() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 20.0;
    s.sensors.gyro_bias_radps = -1e-3;
    s.sensors.gyro_bias_drift_radps_per_s = 2e-4;
    s.sensors.accel_bias_drift_mps2_per_s = [0.0, 0.0, -0.01];
    let samples = run(&s);
    // Mean error over the first and the last 2 s: b + ḃ t at their mid-times.
    let window = |t0: f64, c: usize| {
        let w: Vec<&Sample> = samples
            .iter()
            .filter(|x| x.time_s >= t0 && x.time_s < t0 + 2.0)
            .collect();
        let m = w
            .iter()
            .map(|x| x.measurement.to_array()[c] - x.truth.measurement_clean.to_array()[c])
            .sum::<f64>()
            / w.len() as f64;
        (m, w.len() as f64)
    };
    for (t0, t_mid) in [(0.0, 0.9995), (18.0, 18.9995)] {
        let (g, n) = window(t0, 2);
        let want = -1e-3 + 2e-4 * t_mid;
        assert!(
            (g - want).abs() < 4.0 * s.sensors.gyro_noise_radps / n.sqrt(),
            "{g} vs {want}"
        );
        let (a, n) = window(t0, 3);
        let want = -0.01 * t_mid;
        assert!(
            (a - want).abs() < 4.0 * s.sensors.accel_noise_mps2 / n.sqrt(),
            "{a} vs {want}"
        );
    }
}

// ------------------------------------------------------------ record offset

/// Linear interpolation of a record at `r_m`.
fn record_at(rows: &[models_rail::track::RecordedGeometryRow], r_m: f64) -> f64 {
    let j = rows.partition_point(|row| row.distance_m <= r_m);
    assert!(j > 0 && j < rows.len(), "{r_m} m outside the record");
    let (a, b) = (rows[j - 1], rows[j]);
    let u = (r_m - a.distance_m) / (b.distance_m - a.distance_m);
    a.alignment_m + u * (b.alignment_m - a.alignment_m)
}

#[test]
fn record_offset_shifts_the_record_by_d() {
    // 90 km/h: 2.5 cm per sample, so every tenth leading-wheelset position
    // (k 0.025 + 1.28 m) plus d = 0.97 mod 0.25 m falls on the record's grid.
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.speed_mps = 25.0;
    s.duration_s = 8.0;
    s.recording.noise_m = 0.0;
    let lw = s.vehicle.l_w_m;
    assert_eq!(lw, 1.28);
    for d in [37.22, -12.03] {
        s.recording.offset_m = d;
        let sim = Simulator::new(&s).unwrap();
        let rows = sim.recorded_track_geometry().unwrap();
        // Covers the run and its 10 m margins, shifted by d.
        let (first, last) = (rows[0].distance_m, rows[rows.len() - 1].distance_m);
        assert!(
            first <= -lw - 10.0 + d + 0.25 && first > -lw - 10.0 + d,
            "{first}"
        );
        let end = s.bogie_distance_m(s.duration_s) + lw + 10.0 + d;
        assert!(last >= end - 0.25 && last <= end, "{last} vs {end}");
        let samples = run(&s);
        let mut checked = 0;
        let mut wrong_sign: f64 = 0.0;
        for x in samples.iter().step_by(10) {
            let r = x.distance_m + lw + d;
            let j = ((r / 0.25).round() as i64 - (first / 0.25).round() as i64) as usize;
            assert!(
                (rows[j].distance_m - r).abs() < 1e-9,
                "{} vs {r}",
                rows[j].distance_m
            );
            // The record at s + d is the truth at s (no noise).
            assert!(
                (rows[j].alignment_m - x.truth.alignment_m[0]).abs() < 1e-12,
                "d = {d}: at {} m: record {} vs truth {}",
                x.distance_m + lw,
                rows[j].alignment_m,
                x.truth.alignment_m[0]
            );
            // The other sign would not do.
            let r_wrong = x.distance_m + lw - d;
            if r_wrong > first && r_wrong < last {
                wrong_sign =
                    wrong_sign.max((record_at(&rows, r_wrong) - x.truth.alignment_m[0]).abs());
            }
            checked += 1;
        }
        assert!(checked > 70, "{checked}");
        assert!(wrong_sign > 1e-3, "d = {d}: {wrong_sign}");
    }
}

#[test]
fn record_scale_error_stretches_the_record() {
    let mut s = Scenario::paper("tangent-1in40").unwrap();
    s.duration_s = 20.0;
    s.recording.noise_m = 0.0;
    s.recording.offset_m = 5.0;
    s.recording.scale_error = 1e-3;
    let lw = s.vehicle.l_w_m;
    let rows = Simulator::new(&s)
        .unwrap()
        .recorded_track_geometry()
        .unwrap();
    let samples = run(&s);
    let (mut worst, mut without_scale): (f64, f64) = (0.0, 0.0);
    for x in samples.iter().step_by(7) {
        let sw = x.distance_m + lw;
        let y = x.truth.alignment_m[0];
        // Linear interpolation on the 0.25 m grid: h²/8 |y''| ≈ 1e-5 m on
        // ERRI low.
        worst = worst.max((record_at(&rows, sw * (1.0 + 1e-3) + 5.0) - y).abs());
        if sw > 500.0 {
            without_scale = without_scale.max((record_at(&rows, sw + 5.0) - y).abs());
        }
    }
    assert!(worst < 5e-5, "{worst}");
    assert!(without_scale > 3e-4, "{without_scale}");
}

// ------------------------------------------------------------ bad input

fn parse_error(text: &str) -> (usize, String) {
    match Scenario::from_toml_str(text, "s.toml") {
        Err(RailError::Parse {
            line,
            field: Some(field),
            ..
        }) => (line, field),
        other => panic!("expected a parse error with a field, got {other:?}"),
    }
}

#[test]
fn invalid_profiles_biases_and_offsets_name_the_field() {
    let three = "\n[[speed]]\nlength_m = 100.0\nend_speed_kmh = 200.0\n\
                 [[speed]]\nlength_m = 200.0\nend_speed_kmh = 180.0\n\
                 [[speed]]\nlength_m = 300.0\nend_speed_kmh = -5.0\n";
    let base = SERVICE.replace(
        "[[speed]]\nlength_m = 1700\nend_speed_kmh = 250\n\n[[speed]]\nlength_m = 3000\nend_speed_kmh = 120\n",
        "",
    );
    assert!(!base.contains("[[speed]]"));
    let text = base.clone() + three;
    // 1-based line of the line that reads `line` exactly.
    let line_of = |text: &str, line: &str| text.lines().position(|l| l == line).unwrap() + 1;
    assert_eq!(
        parse_error(&text),
        (
            line_of(&text, "end_speed_kmh = -5.0"),
            "speed[2].end_speed_kmh".into()
        )
    );
    let e = Scenario::from_toml_str(&text, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("field `speed[2].end_speed_kmh`: must be positive and finite, got -5"),
        "{e}"
    );
    let valid = text.replace("end_speed_kmh = -5.0", "end_speed_kmh = 5.0");
    assert!(Scenario::from_toml_str(&valid, "s.toml").is_ok());
    for (bad, field) in [
        ("length_m = 200.0", "speed[1].length_m"),
        ("end_speed_kmh = 180.0", "speed[1].end_speed_kmh"),
    ] {
        let key = bad.split(' ').next().unwrap();
        for value in ["nan", "0.0", "-inf", "inf"] {
            let line = format!("{key} = {value}");
            let replaced = valid.replace(bad, &line);
            assert_eq!(
                parse_error(&replaced),
                (line_of(&replaced, &line), field.into()),
                "{line}"
            );
        }
    }
    // Valid on their own, out of range together: the derived gradient
    // overflows (1e-300 m from 5 to 250 km/h).
    let tiny = valid
        .replace("length_m = 300.0", "length_m = 1e-300")
        .replace("end_speed_kmh = 5.0", "end_speed_kmh = 1e300");
    assert_eq!(parse_error(&tiny).1, "speed[2].length_m");
    // Unknown and missing keys: the TOML parser's error, at its line.
    let unknown =
        base.clone() + "\n[[speed]]\nlength_m = 1.0\nend_speed_kmh = 5.0\nend_speed_mps = 1.0\n";
    let e = Scenario::from_toml_str(&unknown, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("end_speed_mps"), "{e}");
    let missing = base.clone() + "\n[[speed]]\nlength_m = 1.0\n";
    let e = Scenario::from_toml_str(&missing, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("end_speed_kmh"), "{e}");

    // Biases and offsets.
    for (table, bad, field) in [
        (
            "[sensors]",
            "accel_bias_mps2 = [0.0, nan, 0.0]",
            "sensors.accel_bias_mps2[1]",
        ),
        (
            "[sensors]",
            "gyro_bias_radps = inf",
            "sensors.gyro_bias_radps",
        ),
        (
            "[sensors]",
            "gyro_bias_drift_radps_per_s = -inf",
            "sensors.gyro_bias_drift_radps_per_s",
        ),
        (
            "[sensors]",
            "accel_bias_drift_mps2_per_s = [nan, 0, 0]",
            "sensors.accel_bias_drift_mps2_per_s[0]",
        ),
        ("[recording]", "offset_m = nan", "recording.offset_m"),
        ("[recording]", "scale_error = 0.5", "recording.scale_error"),
    ] {
        let text = format!("{base}\n{table}\n{bad}\n");
        let want_line = text.lines().count();
        assert_eq!(parse_error(&text), (want_line, field.to_owned()), "{bad}");
    }
    let text = format!("{base}\n[sensors]\naccel_bias_mps2 = [0.1, 0.2]\n");
    assert!(
        Scenario::from_toml_str(&text, "s.toml").is_err(),
        "three biases"
    );

    // A program's scenario: the library's field names.
    let mut s = service();
    s.speed[1].end_speed_mps = 0.0;
    match Simulator::new(&s) {
        Err(RailError::InvalidParameter { field, .. }) => {
            assert_eq!(field, "speed[1].end_speed_mps")
        }
        other => panic!("{other:?}"),
    }
    s.speed[1].end_speed_mps = 10.0;
    s.speed[0].length_m = f64::INFINITY;
    assert!(matches!(
        s.validate(),
        Err(RailError::InvalidParameter { field, .. }) if field == "speed[0].length_m"
    ));
    assert!(s.bogie_distance_m(1.0).is_nan());
}

// ------------------------------------------------------------ properties

fn segments() -> impl Strategy<Value = (f64, Vec<(f64, f64)>)> {
    (
        1.0f64..100.0,
        prop::collection::vec((1.0f64..5000.0, 1.0f64..100.0), 0..6),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn random_profiles_give_monotone_distance_and_bounded_speed(
        (v0, segs) in segments(),
        start in -500.0f64..500.0,
    ) {
        let seg: Vec<SpeedSegment> = segs
            .iter()
            .map(|&(l, v)| SpeedSegment { length_m: l, end_speed_mps: v })
            .collect();
        let p = SpeedProfile::new(start, v0, &seg).unwrap();
        let total: f64 = segs.iter().map(|s| s.0).sum();
        let t_end = p.time_at_distance_s(start + total) * 1.2 + 1.0;
        let mut previous = f64::NEG_INFINITY;
        for k in 0..=400 {
            let t = t_end * k as f64 / 400.0;
            let s = p.distance_m(t);
            let v = p.speed_mps(t);
            prop_assert!(s > previous || k == 0, "distance not increasing at {t} s");
            previous = s;
            // The speed lies within the end speeds of the segment it is in.
            let (mut sk, mut vk) = (start, v0);
            let mut bounds = None;
            for &(l, v1) in &segs {
                if s < sk + l {
                    bounds = Some((vk.min(v1), vk.max(v1)));
                    break;
                }
                sk += l;
                vk = v1;
            }
            let (lo, hi) = bounds.unwrap_or((vk, vk));
            let tol = 1e-9 * hi;
            prop_assert!(v >= lo - tol && v <= hi + tol, "v {v} outside [{lo}, {hi}] at {t} s");
            let v_of_s = speed_of_distance(start, v0, &segs, s);
            prop_assert!((v - v_of_s).abs() < 1e-8 * hi, "v(t) {v} vs v(s) {v_of_s}");
            let (s_closed, _) = closed_form(start, v0, &segs, t);
            prop_assert!((s - s_closed).abs() < 1e-8 * (s_closed.abs() + total + 1.0));
        }
    }
}
