//! Accuracy and cost of the track-record offset search (docs/estimator.md,
//! "Track-record offset").
//!
//! ```sh
//! cargo run --release -p models-rail --example record_offset_study
//! ```
//!
//! For seeds 6001–6010 it simulates 90 s at 250 km/h on ERRI-low tangent
//! track (linear contact λ = 0.178, the `tangent-1in40` paper scenario;
//! S1002/60E1 1:40 profile contact; the same with an uncertain truth
//! vehicle, creep 15 % and suspension 10 %), shifts the recorded track
//! geometry by d ∈ {−2, −0.7, 0, 0.5, 1.5, 2} m (the row at s + d holds what
//! was at s) and searches the offset on the first 20, 45 and 90 s of the
//! run. It prints, per case and length, how many of the 60 searches were
//! resolved and within 0.1 m of d, the largest and the RMS error, the mean
//! σ and how often the error was within 2σ; then the same on perfect track
//! (no irregularity), and the cost of one search on 90 s.
//! `SEEDS=6001,6002` and `LENGTHS=20` restrict the study.

use models_rail::estimator::{OffsetSample, OffsetSearch, search_record_offset};
use models_rail::simulator::{Scenario, Simulator};
use models_rail::track::RecordedGeometryRow;
use models_rail::vehicle::{VehicleParams, VehicleUncertainty};

const OFFSETS_M: [f64; 6] = [-2.0, -0.7, 0.0, 0.5, 1.5, 2.0];
const TOLERANCE_M: f64 = 0.1;

/// The profile-contact tangent: `tangent-1in40` with S1002/60E1 1:40.
const PROFILE_TOML: &str = "name = \"tangent-s1002-1in40\"\nspeed_kmh = 250.0\nduration_s = 90.0\n\n\
    [[track.segments]]\ntype = \"tangent\"\nlength_m = 6400.0\n\n\
    [track.irregularity]\nlevel = \"low\"\nmin_wavelength_m = 3.0\nmax_wavelength_m = 150.0\n\n\
    [contact]\nmodel = \"profile\"\nwheel = \"s1002\"\nrail = \"60e1\"\ninclination = 40\n";

struct Case {
    name: &'static str,
    scenario: fn() -> Scenario,
    settings: OffsetSearch,
}

fn linear() -> Scenario {
    let mut s = Scenario::paper("tangent-1in40").expect("shipped scenario");
    s.layout = Scenario::from_toml_str(PROFILE_TOML, "<profile>")
        .expect("valid scenario")
        .layout;
    s
}

fn profile() -> Scenario {
    Scenario::from_toml_str(PROFILE_TOML, "<profile>").expect("valid scenario")
}

fn uncertain() -> Scenario {
    let mut s = profile();
    s.vehicle_uncertainty = VehicleUncertainty {
        creep: 0.15,
        suspension: 0.10,
        ..VehicleUncertainty::default()
    };
    s
}

fn perfect() -> Scenario {
    let mut s = linear();
    s.irregularity = None;
    s
}

/// A run's rows, its record and the nominal vehicle.
type Simulated = (Vec<OffsetSample>, Vec<RecordedGeometryRow>, VehicleParams);

/// Simulates `scenario` for 90 s with `seed`: the rows, the record and the
/// nominal vehicle.
fn run(scenario: &Scenario, seed: u64) -> Result<Simulated, Box<dyn std::error::Error>> {
    let mut scenario = scenario.clone();
    scenario.seed = seed;
    scenario.duration_s = 90.0;
    let sim = Simulator::new(&scenario)?;
    let record = sim.recorded_track_geometry()?;
    let rows = sim
        .map(|s| {
            let s = s?;
            let m = s.measurement;
            Ok(OffsetSample {
                distance_m: s.distance_m,
                speed_mps: scenario.speed_mps,
                accel_wheelset_mps2: [m.accel_wheelset1_mps2, m.accel_wheelset2_mps2],
                accel_bogie_mps2: m.accel_bogie_mps2,
                gyro_bogie_radps: m.gyro_bogie_radps,
            })
        })
        .collect::<Result<Vec<_>, models_rail::RailError>>()?;
    // The search is told the nominal vehicle, as a user would be.
    Ok((rows, record, scenario.vehicle))
}

/// CPU time of this (single-threaded) process (ns), from
/// `/proc/self/schedstat`, so that the cost does not count the time the
/// machine spent on other work; wall-clock time where that file is absent.
fn cpu_ns(start: std::time::Instant) -> f64 {
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .unwrap_or_else(|| start.elapsed().as_secs_f64() * 1e9)
}

fn shifted(record: &[RecordedGeometryRow], d_m: f64) -> Vec<RecordedGeometryRow> {
    record
        .iter()
        .map(|r| RecordedGeometryRow {
            distance_m: r.distance_m + d_m,
            ..*r
        })
        .collect()
}

#[derive(Default)]
struct Tally {
    n: usize,
    resolved: usize,
    pass: usize,
    max_err: f64,
    sum_err2: f64,
    sum_sigma: f64,
    within_2sigma: usize,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|_| (6001..=6010).collect());
    let lengths_s: Vec<f64> = std::env::var("LENGTHS")
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|_| vec![20.0, 45.0, 90.0]);
    let conical = OffsetSearch {
        contact_angle_ratio_rad_per_mm: 0.0,
        ..OffsetSearch::default()
    };
    let cases = [
        Case {
            name: "linear λ = 0.178",
            scenario: linear,
            settings: conical,
        },
        Case {
            name: "S1002/60E1 1:40",
            scenario: profile,
            settings: OffsetSearch::default(),
        },
        Case {
            name: "S1002/60E1 1:40, uncertain vehicle",
            scenario: uncertain,
            settings: OffsetSearch::default(),
        },
    ];
    println!(
        "| case | run | resolved | within {TOLERANCE_M} m | max error (m) | RMS error (m) | mean σ (m) | error ≤ 2σ |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut cost_ms = Vec::new();
    let clock = std::time::Instant::now();
    for case in &cases {
        let mut tallies: Vec<Tally> = lengths_s.iter().map(|_| Tally::default()).collect();
        let mut per_seed = Vec::new();
        for &seed in &seeds {
            let (rows, record, vehicle) = run(&(case.scenario)(), seed)?;
            let mut seed_line = format!("  seed {seed}:");
            for (tally, &length) in tallies.iter_mut().zip(&lengths_s) {
                let n_rows = ((length * 1000.0).round() as usize + 1).min(rows.len());
                let mut errors = Vec::new();
                for d in OFFSETS_M {
                    let start = cpu_ns(clock);
                    let f = search_record_offset(
                        &rows[..n_rows],
                        &shifted(&record, d),
                        &vehicle,
                        &case.settings,
                    )?;
                    if length == 90.0 {
                        cost_ms.push((cpu_ns(clock) - start) * 1e-6);
                    }
                    let err = f.offset_m - d;
                    tally.n += 1;
                    tally.resolved += usize::from(f.resolved);
                    tally.pass += usize::from(f.resolved && err.abs() <= TOLERANCE_M);
                    tally.max_err = tally.max_err.max(err.abs());
                    tally.sum_err2 += err * err;
                    tally.sum_sigma += f.sigma_m;
                    tally.within_2sigma += usize::from(err.abs() <= 2.0 * f.sigma_m);
                    errors.push(err);
                }
                let mean = errors.iter().sum::<f64>() / errors.len() as f64;
                seed_line += &format!(" {length} s {mean:+.3}");
            }
            per_seed.push(seed_line);
        }
        for (tally, length) in tallies.iter().zip(&lengths_s) {
            let n = tally.n as f64;
            println!(
                "| {} | {length} s | {}/{} | {}/{} | {:.3} | {:.3} | {:.3} | {}/{} |",
                case.name,
                tally.resolved,
                tally.n,
                tally.pass,
                tally.n,
                tally.max_err,
                (tally.sum_err2 / n).sqrt(),
                tally.sum_sigma / n,
                tally.within_2sigma,
                tally.n
            );
        }
        eprintln!("{} (mean error over the six offsets, m):", case.name);
        for line in per_seed {
            eprintln!("{line}");
        }
    }
    // Perfect track: nothing to place the record by.
    let mut resolved = vec![0; lengths_s.len()];
    for &seed in &seeds {
        let (rows, record, vehicle) = run(&perfect(), seed)?;
        for (count, &length) in resolved.iter_mut().zip(&lengths_s) {
            let n_rows = ((length * 1000.0).round() as usize + 1).min(rows.len());
            let f = search_record_offset(&rows[..n_rows], &record, &vehicle, &conical)?;
            *count += usize::from(f.resolved);
        }
    }
    let mut line = String::from("perfect track (linear, no irregularity), resolved:");
    for (count, length) in resolved.iter().zip(&lengths_s) {
        line += &format!(" {length} s {count}/{}", seeds.len());
    }
    println!("\n{line}");
    if !cost_ms.is_empty() {
        cost_ms.sort_by(f64::total_cmp);
        println!(
            "cost of one search on 90 s (6250 m, 90 001 rows), CPU time: median {:.0} ms, range {:.0}–{:.0} ms",
            cost_ms[cost_ms.len() / 2],
            cost_ms[0],
            cost_ms[cost_ms.len() - 1]
        );
    }
    Ok(())
}
