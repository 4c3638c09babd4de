//! Tables and figures of `docs/vehicle.md` and `docs/simulator.md`.
//!
//! ```text
//! cargo run --release --example vehicle_figures -- [OUT_DIR]
//! ```
//!
//! Prints the markdown tables (critical speed against conicity for several
//! yaw dampers, modes at 250 km/h, steady curving in the 2850 m arc) and
//! writes the figures (PNG and SVG) and the data behind them (CSV) into
//! `OUT_DIR` (default `docs/figures/vehicle`).
//!
//! The charts are drawn by `conicity::plot` (through the small `chart`
//! adapter at the end of this file), with the font vendored in
//! `assets/fonts/`.

use std::error::Error;
use std::fmt::Write as _;
use std::path::PathBuf;

use models_rail::simulator::{ConicitySpec, ContactSpec, Scenario, Simulator};
use models_rail::track::{Alignment, ErriLevel, ErriSpectrum, IrregularitySpec};
use models_rail::vehicle::{State, VehicleParams, half_vehicle, stability};

use chart::{Chart, Series};

type Res<T> = Result<T, Box<dyn Error>>;

fn main() -> Res<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "docs/figures/vehicle".into()),
    );
    std::fs::create_dir_all(&out)?;
    let p = VehicleParams::design_default()?;
    critical_speed(&p, &out)?;
    modes(&p)?;
    curving(&p)?;
    runs(&out)?;
    erri(&out)?;
    profile_runs()?;
    Ok(())
}

/// The numbers of docs/simulator.md on the profile contact: the limit cycle
/// in the arc, and the amplitudes a profile run with ERRI-low alignment
/// visits.
fn profile_runs() -> Res<()> {
    let mut s = Scenario::paper("curves-s1002-1in40")?;
    s.start_distance_m = 600.0;
    s.duration_s = 600.0 / s.speed_mps;
    let arc: Vec<_> = Simulator::new(&s)?
        .filter(|x| {
            x.as_ref()
                .map_or(true, |x| x.distance_m > 1000.0 && x.distance_m < 1200.0)
        })
        .collect::<Result<_, _>>()?;
    let y1: Vec<f64> = arc
        .iter()
        .map(|x| x.truth.state[State::YW1.index()])
        .collect();
    let y2: Vec<f64> = arc
        .iter()
        .map(|x| x.truth.state[State::YW2.index()])
        .collect();
    let a1: Vec<f64> = arc
        .iter()
        .map(|x| x.truth.measurement_clean.accel_wheelset1_mps2)
        .collect();
    let range = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    };
    let mean = y1.iter().sum::<f64>() / y1.len() as f64;
    let ups: Vec<f64> = arc
        .windows(2)
        .zip(y1.windows(2))
        .filter(|(_, y)| y[0] < mean && y[1] >= mean)
        .map(|(x, _)| x[1].time_s)
        .collect();
    let f = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
    let (r1, r2, ra) = (range(&y1), range(&y2), range(&a1));
    let last = &arc[arc.len() - 1].truth;
    println!(
        "\nprofile contact, arc 1000–1200 m: yw1 {:.3}–{:.3} mm at {f:.2} Hz ({:.1} m), yw2 {:.3}–{:.3} mm, \
         axle box 1 {:.2} to {:.2} m/s²; conicity_true {:.3} / {:.3}, secant {:.3} / {:.3} at the end",
        r1.0 * 1e3,
        r1.1 * 1e3,
        s.speed_mps / f,
        r2.0 * 1e3,
        r2.1 * 1e3,
        ra.0,
        ra.1,
        last.conicity_true[0],
        last.conicity_true[1],
        last.secant_conicity[0],
        last.secant_conicity[1]
    );
    for name in ["tangent-1in40", "curves-s1002-1in40"] {
        let mut s = Scenario::paper(name)?;
        s.contact = Scenario::paper("curves-s1002-1in40")?.contact;
        s.irregularity = Some(IrregularitySpec::new(ErriLevel::Low));
        let (mut peak, mut n, mut bins, mut amp, mut lam) = (0.0_f64, 0.0, [0.0; 6], 0.0, 0.0);
        for x in Simulator::new(&s)? {
            let t = x?.truth;
            peak = peak.max((t.state[State::YW1.index()] - t.alignment_m[0]).abs());
            let a = t.amplitude_m[0] * 1e3;
            bins[(a as usize).min(5)] += 1.0;
            amp += a;
            lam += t.conicity_true[0];
            n += 1.0;
        }
        let shares: Vec<String> = bins
            .iter()
            .map(|b| format!("{:.1} %", 100.0 * b / n))
            .collect();
        println!(
            "{name} with profile contact and ERRI low: peak |yw1 − y_irr| {:.2} mm, amplitude shares \
             (0–1, 1–2, 2–3, 3–4, 4–5, > 5 mm) {shares:?}, mean amplitude {:.2} mm, mean true conicity {:.3}",
            peak * 1e3,
            amp / n,
            lam / n
        );
    }
    Ok(())
}

fn critical_speed(p: &VehicleParams, out: &std::path::Path) -> Res<()> {
    let search = stability::CriticalSpeedSearch {
        tolerance_mps: 0.1 / 3.6,
        ..Default::default()
    };
    // Fine grid for the figure's CSV, the docs' rows for the table.
    let conicities: Vec<f64> = (2..=50).map(|i| 0.01 * i as f64).collect();
    let table_rows = [0.05, 0.1, 0.15, 0.178, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5];
    let dampers = [0.0, 300e3, 500e3, 600e3, 700e3];
    let mut variants: Vec<VehicleParams> = dampers
        .iter()
        .map(|&c| VehicleParams {
            c_yaw_ns_per_m: c,
            ..*p
        })
        .collect();
    // The quasi-static check of DESIGN.md §5: 500 kNs/m, f11 = f22 = 10 MN.
    variants.push(VehicleParams {
        c_yaw_ns_per_m: 500e3,
        f11_n: 10e6,
        f22_n: 10e6,
        ..*p
    });
    let mut csv = String::from("conicity");
    for c in dampers {
        write!(csv, ",c_yaw_{:.0}_kns_per_m", c / 1e3)?;
    }
    csv.push_str(",c_yaw_500_kns_per_m_f11_f22_10MN\n");
    let curves = variants
        .iter()
        .map(|q| stability::critical_speed_curve(q, &conicities, &search))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, lam) in conicities.iter().enumerate() {
        write!(csv, "{lam:.2}")?;
        for c in &curves {
            write!(
                csv,
                ",{}",
                c[i].critical_speed_kmh
                    .map_or(String::new(), |x| format!("{x:.2}"))
            )?;
        }
        csv.push('\n');
    }
    println!(
        "| conicity | C_yaw 0 | 300 | 500 | **600 (default)** | 700 | 500, f11 = f22 = 10 MN |"
    );
    println!("|---|---|---|---|---|---|---|");
    let fmt = |x: Option<f64>| x.map_or("> 800".into(), |x| format!("{x:.0}"));
    for lam in table_rows {
        let v = variants
            .iter()
            .map(|q| Ok(stability::critical_speed_mps(q, lam, &search)?.map(|v| v * 3.6)))
            .collect::<Res<Vec<_>>>()?;
        println!(
            "| {lam} | {} | {} | {} | **{}** | {} | {} |",
            fmt(v[0]),
            fmt(v[1]),
            fmt(v[2]),
            fmt(v[3]),
            fmt(v[4]),
            fmt(v[5])
        );
    }
    for lam in [0.178, 0.35] {
        let v = stability::critical_speed_mps(p, lam, &search)?.map(|v| v * 3.6);
        println!("critical speed at λ = {lam}: {v:?} km/h");
    }
    std::fs::write(out.join("critical_speed.csv"), csv)?;
    let names = [
        "no yaw damper",
        "C_yaw 300 kNs/m",
        "C_yaw 500 kNs/m",
        "C_yaw 600 kNs/m (default)",
        "C_yaw 700 kNs/m",
        "C_yaw 500 kNs/m, f11 = f22 = 10 MN",
    ];
    let mut series: Vec<Series> = curves
        .iter()
        .zip(names)
        .map(|(c, n)| Series {
            name: n.into(),
            points: c
                .iter()
                .filter_map(|pt| pt.critical_speed_kmh.map(|v| (pt.conicity, v)))
                .collect(),
            dashed: n.contains("10 MN"),
        })
        .collect();
    for (v, n) in [
        (250.0, "250 km/h (service)"),
        (275.0, "275 km/h (EN 14363: 1.1 × 250)"),
    ] {
        series.push(Series {
            name: n.into(),
            points: vec![(0.02, v), (0.5, v)],
            dashed: true,
        });
    }
    Chart {
        title: "Critical (hunting) speed of the half vehicle against equivalent conicity".into(),
        x_label: "equivalent conicity (both wheelsets)".into(),
        y_label: "critical speed (km/h)".into(),
        series,
        log_x: false,
        log_y: false,
    }
    .write(&out.join("critical_speed"))?;
    Ok(())
}

fn modes(p: &VehicleParams) -> Res<()> {
    println!(
        "\n| conicity | least-damped mode at 250 km/h: frequency (Hz) | damping ratio | wavelength (m) |"
    );
    println!("|---|---|---|---|");
    let v = 250.0 / 3.6;
    for lam in [0.05, 0.1, 0.178, 0.25, 0.35] {
        let m = stability::modes(p, v, [lam, lam])?;
        let least = m
            .iter()
            .filter(|m| m.imag_rad_per_s > 0.0)
            .min_by(|a, b| a.damping_ratio.total_cmp(&b.damping_ratio))
            .ok_or("no oscillatory mode")?;
        println!(
            "| {lam} | {:.2} | {:.3} | {:.1} |",
            least.frequency_hz,
            least.damping_ratio,
            v / least.frequency_hz
        );
    }
    Ok(())
}

fn curving(p: &VehicleParams) -> Res<()> {
    let v = 250.0 / 3.6;
    let kappa = 1.0 / 2850.0;
    let phi = (160.0_f64 / 1500.0).asin();
    println!(
        "\n| conicity | yw1 (mm) | yw2 (mm) | yb (mm) | ycb (mm) | ψw1 (mrad) | ψw2 (mrad) | ψb (mrad) | b0 r0 κ/λ (mm) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for lam in [0.1, 0.178, 0.25, 0.35] {
        let x = half_vehicle::static_solution(p, v, [lam, lam], kappa, phi, [0.0, 0.0])?;
        let mm = |s: State| x[s.index()] * 1e3;
        println!(
            "| {lam} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |",
            mm(State::YW1),
            mm(State::YW2),
            mm(State::YB),
            mm(State::YCB),
            mm(State::PSIW1),
            mm(State::PSIW2),
            mm(State::PSIB),
            p.b0_m * p.r0_m * kappa / lam * 1e3
        );
    }
    Ok(())
}

/// Example runs: the first 10 s of tangent-1in40, and the curve scenario
/// with linear contact (λ = 0.178) and with the profiles, as CSV and figures.
fn runs(out: &std::path::Path) -> Res<()> {
    let mut s = Scenario::paper("tangent-1in40")?;
    s.duration_s = 10.0;
    let mut csv = String::from(
        "time_s,distance_m,alignment_w1_m,yw1_m,yw2_m,amplitude_w1_m,accel_wheelset1_mps2\n",
    );
    let (mut n, mut sum) = (0.0, [0.0; 2]);
    let mut pts: [Vec<(f64, f64)>; 3] = Default::default();
    for x in Simulator::new(&s)? {
        let x = x?;
        let y1 = x.truth.state[State::YW1.index()];
        if (x.time_s * 1000.0).round() as i64 % 10 == 0 {
            writeln!(
                csv,
                "{},{},{},{},{},{},{}",
                x.time_s,
                x.distance_m,
                x.truth.alignment_m[0],
                y1,
                x.truth.state[State::YW2.index()],
                x.truth.amplitude_m[0],
                x.measurement.accel_wheelset1_mps2
            )?;
            let s1 = x.distance_m + s.vehicle.l_w_m;
            pts[0].push((s1, x.truth.alignment_m[0] * 1e3));
            pts[1].push((s1, y1 * 1e3));
            pts[2].push((s1, (y1 - x.truth.alignment_m[0]) * 1e3));
        }
        if x.time_s > 2.0 {
            n += 1.0;
            sum[0] += (y1 - x.truth.alignment_m[0]).powi(2);
            sum[1] += x.truth.alignment_m[0].powi(2);
        }
    }
    println!(
        "\ntangent-1in40, 2–10 s: RMS alignment {:.2} mm, RMS yw1 − y_irr {:.2} mm",
        (sum[1] / n).sqrt() * 1e3,
        (sum[0] / n).sqrt() * 1e3
    );
    std::fs::write(out.join("run_tangent_1in40.csv"), csv)?;
    let [a, b, c] = pts;
    Chart {
        title: "tangent-1in40 (ERRI low, λ = 0.178, 250 km/h): leading wheelset, first 10 s".into(),
        x_label: "distance of the leading wheelset (m)".into(),
        y_label: "lateral displacement (mm)".into(),
        series: vec![
            Series {
                name: "rail alignment y_irr,1".into(),
                points: a,
                dashed: true,
            },
            Series {
                name: "wheelset y_w1".into(),
                points: b,
                dashed: false,
            },
            Series {
                name: "relative y_w1 − y_irr,1".into(),
                points: c,
                dashed: false,
            },
        ],
        log_x: false,
        log_y: false,
    }
    .write(&out.join("run_tangent_1in40"))?;

    let mut csv = String::from(
        "contact,time_s,distance_m,curvature_per_m,cant_rad,yw1_m,yw2_m,accel_wheelset1_mps2,gyro_bogie_radps,conicity_true_1,conicity_true_2\n",
    );
    let mut disp = Vec::new();
    let mut accel = Vec::new();
    let mut cycle = Vec::new();
    for (label, contact) in [
        (
            "linear",
            Some(ContactSpec::Linear {
                conicity: ConicitySpec::Both(0.178),
            }),
        ),
        ("profile", None),
    ] {
        let mut s = Scenario::paper("curves-s1002-1in40")?;
        if let Some(c) = contact {
            s.contact = c;
        }
        let v = s.speed_mps;
        let mut y: [Vec<(f64, f64)>; 2] = Default::default();
        let mut y_fine: [Vec<(f64, f64)>; 2] = Default::default();
        let (mut a1, mut ab, mut a_want) = (Vec::new(), Vec::new(), Vec::new());
        for x in Simulator::new(&s)? {
            let x = x?;
            let t = &x.truth;
            // 0.3 s of the arc at the full 1 kHz, for the limit cycle.
            if label == "profile" && x.distance_m >= 1100.0 && x.distance_m < 1100.0 + 0.3 * v {
                y_fine[0].push((x.time_s, t.state[State::YW1.index()] * 1e3));
                y_fine[1].push((x.time_s, t.state[State::YW2.index()] * 1e3));
            }
            if (x.time_s * 1000.0).round() as i64 % 20 != 0 {
                continue;
            }
            writeln!(
                csv,
                "{label},{},{},{},{},{},{},{},{},{},{}",
                x.time_s,
                x.distance_m,
                t.curvature_per_m,
                t.cant_rad,
                t.state[State::YW1.index()],
                t.state[State::YW2.index()],
                t.measurement_clean.accel_wheelset1_mps2,
                t.measurement_clean.gyro_bogie_radps,
                t.conicity_true[0],
                t.conicity_true[1]
            )?;
            y[0].push((x.distance_m, t.state[State::YW1.index()] * 1e3));
            y[1].push((x.distance_m, t.state[State::YW2.index()] * 1e3));
            if label == "linear" {
                a1.push((x.distance_m, t.measurement_clean.accel_wheelset1_mps2));
                ab.push((x.distance_m, t.measurement_clean.accel_bogie_mps2));
                a_want.push((
                    x.distance_m,
                    -(v * v * t.curvature_per_m - s.vehicle.g_mps2 * t.cant_rad),
                ));
            }
        }
        let [y1, y2] = y;
        disp.push(Series {
            name: format!("y_w1, {label} contact"),
            points: y1,
            dashed: label == "linear",
        });
        disp.push(Series {
            name: format!("y_w2, {label} contact"),
            points: y2,
            dashed: label == "linear",
        });
        if label == "linear" {
            accel.push(Series {
                name: "axle box 1 (no noise)".into(),
                points: a1,
                dashed: false,
            });
            accel.push(Series {
                name: "bogie (no noise)".into(),
                points: ab,
                dashed: false,
            });
            accel.push(Series {
                name: "−(v²κ − gφ) at the bogie centre".into(),
                points: a_want,
                dashed: true,
            });
        } else {
            let [f1, f2] = y_fine;
            let (t0, t1) = (f1[0].0, f1[f1.len() - 1].0);
            cycle.push(Series {
                name: "y_w1 (leading)".into(),
                points: f1,
                dashed: false,
            });
            cycle.push(Series {
                name: "y_w2 (trailing)".into(),
                points: f2,
                dashed: false,
            });
            cycle.push(Series {
                name: "contact jump of S1002/60E1 1:40 (y ≈ 0.22 mm)".into(),
                points: vec![(t0, 0.22), (t1, 0.22)],
                dashed: true,
            });
        }
    }
    std::fs::write(out.join("run_curves.csv"), csv)?;
    Chart {
        title: "curves-s1002-1in40 at 250 km/h: wheelset lateral displacements".into(),
        x_label: "distance of the bogie centre (m)".into(),
        y_label: "lateral displacement (mm)".into(),
        series: disp,
        log_x: false,
        log_y: false,
    }
    .write(&out.join("run_curves_displacement"))?;
    Chart {
        title: "curves-s1002-1in40, linear contact λ = 0.178: accelerometers read the uncompensated acceleration"
            .into(),
        x_label: "distance of the bogie centre (m)".into(),
        y_label: "lateral acceleration (m/s²)".into(),
        series: accel,
        log_x: false,
        log_y: false,
    }
    .write(&out.join("run_curves_accelerometer"))?;
    Chart {
        title: "curves-s1002-1in40, profile contact: 17 Hz limit cycle of the leading wheelset in the arc"
            .into(),
        x_label: "time (s)".into(),
        y_label: "lateral displacement (mm)".into(),
        series: cycle,
        log_x: false,
        log_y: false,
    }
    .write(&out.join("run_curves_limit_cycle"))?;
    Ok(())
}

/// The ERRI spectra: a Welch-type estimate of synthesised series (Hann
/// window, 1024 m segments, 50 % overlap, DFT at log-spaced frequencies)
/// against the formula.
fn erri(out: &std::path::Path) -> Res<()> {
    use std::f64::consts::PI;
    let dx = 0.5;
    let seg = 2048;
    let mut series = Vec::new();
    let mut csv =
        String::from("level,omega_rad_per_m,welch_m2_per_rad_per_m,formula_m2_per_rad_per_m\n");
    for (level, name, seed) in [(ErriLevel::Low, "low", 5), (ErriLevel::High, "high", 6)] {
        let spec = IrregularitySpec::new(level);
        let length = 20_000.0;
        let table = Alignment::synthesise(&spec, seed)?.tabulate(0.0, length, dx)?;
        let y: Vec<f64> = (0..(length / dx) as usize)
            .map(|j| table.value_m(j as f64 * dx))
            .collect();
        let w: Vec<f64> = (0..seg)
            .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / seg as f64).cos())
            .collect();
        let w2: f64 = w.iter().map(|v| v * v).sum();
        let formula = ErriSpectrum::new(level);
        let (lo, hi) = spec.band_rad_per_m();
        let mut est = Vec::new();
        let mut want = Vec::new();
        for k in 0..80 {
            let omega = (0.6 * lo) * ((1.5 * hi) / (0.6 * lo)).powf(k as f64 / 79.0);
            let (mut acc, mut nseg) = (0.0, 0);
            let mut start = 0;
            while start + seg <= y.len() {
                let (mut re, mut im) = (0.0, 0.0);
                for (i, (yi, wi)) in y[start..start + seg].iter().zip(&w).enumerate() {
                    let ph = omega * i as f64 * dx;
                    re += yi * wi * ph.cos();
                    im -= yi * wi * ph.sin();
                }
                acc += re * re + im * im;
                nseg += 1;
                start += seg / 2;
            }
            let p = 2.0 * dx * acc / (w2 * nseg as f64) / (2.0 * PI);
            let f = formula.psd_m2_per_rad_per_m(omega);
            writeln!(csv, "{name},{omega},{p},{f}")?;
            // Outside the band the estimate drops by orders of magnitude
            // (window leakage only); show it down to 1e-10.
            if p > 1e-10 {
                est.push((omega, p));
            }
            if omega >= lo && omega <= hi {
                want.push((omega, f));
            }
        }
        series.push(Series {
            name: format!("synthesised, Welch estimate ({name})"),
            points: est,
            dashed: false,
        });
        series.push(Series {
            name: format!("ERRI B176 formula ({name}), 3–150 m"),
            points: want,
            dashed: true,
        });
    }
    std::fs::write(out.join("erri_spectrum.csv"), csv)?;
    Chart {
        title: "ERRI B176 lateral alignment: synthesised series against the formula".into(),
        x_label: "spatial angular frequency Ω (rad/m)".into(),
        y_label: "one-sided PSD (m²/(rad/m))".into(),
        series,
        log_x: true,
        log_y: true,
    }
    .write(&out.join("erri_spectrum"))?;
    Ok(())
}

/// The example's charts, drawn by the tool's chart helper
/// ([`conicity::plot`]: title, axis labels, legend, PNG with the vendored
/// DejaVu font, and SVG), so the project has one chart helper.
mod chart {
    use std::path::Path;

    use conicity::plot::{LegendPosition, LineChart, Series as PlotSeries};

    /// One line.
    pub struct Series {
        pub name: String,
        pub points: Vec<(f64, f64)>,
        pub dashed: bool,
    }

    /// A chart of several lines.
    pub struct Chart {
        pub title: String,
        pub x_label: String,
        pub y_label: String,
        pub series: Vec<Series>,
        pub log_x: bool,
        pub log_y: bool,
    }

    impl Chart {
        /// Writes `<stem>.png` and `<stem>.svg`.
        pub fn write(&self, stem: &Path) -> Result<(), Box<dyn std::error::Error>> {
            let mut chart = LineChart::new(&self.title, &self.x_label, &self.y_label)
                .with_legend(LegendPosition::UpperRight);
            chart.log_x = self.log_x;
            chart.log_y = self.log_y;
            for s in &self.series {
                let series = if s.dashed {
                    PlotSeries::dashed(s.name.clone(), s.points.clone())
                } else {
                    PlotSeries::line(s.name.clone(), s.points.clone())
                };
                chart = chart.with_series(series);
            }
            chart.write(stem)?;
            Ok(())
        }
    }
}
