//! The simulator: integrates the truth model and streams the sensor
//! samples ([`Simulator`], an iterator of [`Sample`]s).

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use rand_distr::{Distribution, Normal};

use super::dynamics::TruthModel;
use super::envelope::RunningMax;
use super::scenario::{Scenario, SensorNoise};
use crate::contact::ContactTable;
use crate::track::{Alignment, RecordDistanceMap, RecordedGeometryRow, record_geometry_mapped};
use crate::vehicle::{N_DYNAMIC, N_STATES, State, VehicleDraw, VehicleParams};
use crate::{RailError, Result};

/// RNG stream of the sensor noise (the irregularity uses stream 0 of the
/// same seed, the recording stream 2, the truth vehicle's draw stream 3),
/// so they are independent.
const SENSOR_STREAM: u64 = 1;
/// RNG stream of the recording noise.
const RECORDING_STREAM: u64 = 2;
/// Track beyond the run that the alignment table and the record cover (m).
const MARGIN_M: f64 = 10.0;

/// The four sensors of DESIGN.md §2, with noise and bias (the measurement
/// CSV; [`Truth::measurement_clean`] without either).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Axle-box lateral accelerometer, leading wheelset (m/s²): ÿ_w1 − (v²κ₁ − gφ₁).
    pub accel_wheelset1_mps2: f64,
    /// Axle-box lateral accelerometer, trailing wheelset (m/s²).
    pub accel_wheelset2_mps2: f64,
    /// Bogie yaw-rate gyro (rad/s): ψ̇_b − v κ_b.
    pub gyro_bogie_radps: f64,
    /// Bogie lateral accelerometer (m/s²): ÿ_b − (v²κ_b − gφ_b).
    pub accel_bogie_mps2: f64,
}

impl Measurement {
    /// As an array in CSV order.
    pub fn to_array(&self) -> [f64; 4] {
        [
            self.accel_wheelset1_mps2,
            self.accel_wheelset2_mps2,
            self.gyro_bogie_radps,
            self.accel_bogie_mps2,
        ]
    }
}

/// What really happened at a sample (the truth CSV).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Curvature at the bogie centre (1/m).
    pub curvature_per_m: f64,
    /// Cant angle at the bogie centre (rad).
    pub cant_rad: f64,
    /// The conicity function at each wheelset's instantaneous amplitude
    /// (the given conicity for the linear contact).
    pub conicity_true: [f64; 2],
    /// EN 15302 kinematic equivalent conicity at 3 mm amplitude of each
    /// wheelset's contact: a constant of the run (the given λ_i for the
    /// linear contact), see [`Simulator::tan_gamma_e_3mm_true`].
    pub tan_gamma_e_3mm_true: [f64; 2],
    /// Lateral alignment of the rails at each wheelset (m).
    pub alignment_m: [f64; 2],
    /// Instantaneous amplitude of |y_w − y_irr| (m), see the envelope docs.
    pub amplitude_m: [f64; 2],
    /// Secant conicity Δr(y_rel)/(2 y_rel) at the current relative
    /// displacement: the λ a linear model needs to reproduce the present
    /// creep moment (equal to λ for linear contact; in steady curving on
    /// profiles it differs from the conicity function at the amplitude).
    pub secant_conicity: [f64; 2],
    /// The 16 states of DESIGN.md §3 in [`State`] order (κ, φ at the bogie).
    pub state: [f64; N_STATES],
    /// The sensors without noise and without bias: the physical specific
    /// forces and yaw rate.
    pub measurement_clean: Measurement,
}

/// One sample of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time since the start (s).
    pub time_s: f64,
    /// Distance of the bogie centre along the track (m); the leading
    /// wheelset is at `distance_m + l_w`, the trailing at `distance_m − l_w`.
    pub distance_m: f64,
    /// Speed of the bogie at this sample (m/s): constant, or v(s(t)) of the
    /// scenario's speed profile.
    pub speed_mps: f64,
    /// Noisy sensors.
    pub measurement: Measurement,
    /// Truth.
    pub truth: Truth,
}

/// The truth simulator. Iterate over it (or call [`Simulator::next_sample`])
/// to get the samples at the sensor rate, starting with the initial state at
/// t = 0.
///
/// # Example
/// ```
/// use models_rail::simulator::{Scenario, Simulator};
/// let mut scenario = Scenario::paper("tangent-1in40")?;
/// scenario.duration_s = 0.1;
/// let samples: Vec<_> = Simulator::new(&scenario)?.collect::<Result<_, _>>()?;
/// assert_eq!(samples.len(), 101); // 1 kHz, both ends included
/// assert!((samples[100].time_s - 0.1).abs() < 1e-12);
/// # Ok::<(), models_rail::RailError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulator {
    model: TruthModel,
    q: [f64; N_DYNAMIC],
    next_index: usize,
    samples: usize,
    substeps: usize,
    substep_s: f64,
    sample_period_s: f64,
    rng: ChaCha20Rng,
    accel_noise: Normal<f64>,
    gyro_noise: Normal<f64>,
    /// Amplitude windows over distance (a speed profile) rather than over a
    /// sample count (constant speed).
    envelope_over_distance: bool,
    envelopes: [RunningMax; 2],
    /// Biases (and their drift) added to the noisy readings.
    sensors: SensorNoise,
    recording: (f64, f64, u64, RecordDistanceMap),
    range_m: (f64, f64),
    vehicle_draw: VehicleDraw,
    tan_gamma_e_3mm: [f64; 2],
}

impl Simulator {
    /// Builds the simulator for a scenario: validates it, draws the truth
    /// vehicle ([`Scenario::truth_vehicle`]), synthesises the irregularity
    /// over the run (plus margins), builds each wheelset's contact law.
    ///
    /// # Errors
    /// [`RailError::InvalidParameter`] for an invalid scenario; profile and
    /// table file errors and errors of the contact geometry for nonlinear
    /// contact.
    pub fn new(scenario: &Scenario) -> Result<Simulator> {
        scenario.validate()?;
        let vehicle_draw = scenario.truth_vehicle_draw()?;
        let p = vehicle_draw.vehicle;
        let speed = scenario.speed_profile()?;
        let s0 = scenario.start_distance_m - p.l_w_m - MARGIN_M;
        let s1 = speed.distance_m(scenario.duration_s) + p.l_w_m + MARGIN_M;
        let alignment = match &scenario.irregularity {
            // Faded in from the trailing wheelset's start position.
            Some(spec) => Some(
                Alignment::synthesise(spec, scenario.seed)?
                    .tabulate(s0, s1, spec.grid_spacing_m)?
                    .with_fade_in(scenario.start_distance_m - p.l_w_m, spec.fade_in_m),
            ),
            None => None,
        };
        let contact = super::profile_contact::build(scenario)?;
        let tan_gamma_e_3mm = [0, 1].map(|i| contact.wheelsets[i].tan_gamma_e_3mm());
        // Constant speed: the window as a whole number of samples (as
        // before speed profiles); a profile: over distance (envelope.rs).
        let envelope_over_distance = !speed.is_constant();
        let v = scenario.speed_mps;
        let model = TruthModel::new(p, speed, scenario.layout.clone(), alignment, contact);
        let sim = &scenario.simulation;
        let sample_period_s = 1.0 / sim.sample_rate_hz;
        let substeps = (sample_period_s / sim.substep_s - 1e-9).ceil().max(1.0) as usize;
        let samples = (scenario.duration_s * sim.sample_rate_hz + 1e-9).floor() as usize + 1;
        let envelope = || {
            if envelope_over_distance {
                RunningMax::over_distance(sim.amplitude_window_m)
            } else {
                let window = (sim.amplitude_window_m / (v * sample_period_s))
                    .round()
                    .max(1.0) as usize;
                RunningMax::new(window)
            }
        };
        let mut rng = ChaCha20Rng::seed_from_u64(scenario.seed);
        rng.set_stream(SENSOR_STREAM);
        let noise = |sigma: f64, field: &str| {
            Normal::new(0.0, sigma).map_err(|_| RailError::invalid(field, format!("bad σ {sigma}")))
        };
        Ok(Simulator {
            model,
            q: scenario.initial_state,
            next_index: 0,
            samples,
            substeps,
            substep_s: sample_period_s / substeps as f64,
            sample_period_s,
            rng,
            accel_noise: noise(
                scenario.sensors.accel_noise_mps2,
                "sensors.accel_noise_mps2",
            )?,
            gyro_noise: noise(
                scenario.sensors.gyro_noise_radps,
                "sensors.gyro_noise_radps",
            )?,
            envelope_over_distance,
            envelopes: [envelope(), envelope()],
            sensors: scenario.sensors,
            recording: (
                scenario.recording.spacing_m,
                scenario.recording.noise_m,
                scenario.seed,
                scenario.recording.distance_map(),
            ),
            range_m: (s0, s1),
            vehicle_draw,
            tan_gamma_e_3mm,
        })
    }

    /// The vehicle the simulator integrates (the truth vehicle: the
    /// scenario's nominal one with its uncertainty drawn).
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{Scenario, Simulator};
    /// let mut s = Scenario::paper("tangent-1in40")?;
    /// s.duration_s = 0.01;
    /// s.vehicle_uncertainty.creep = 0.3;
    /// let sim = Simulator::new(&s)?;
    /// assert_eq!(sim.vehicle(), &s.truth_vehicle()?);
    /// assert_ne!(sim.vehicle().f22_n, s.vehicle.f22_n);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn vehicle(&self) -> &VehicleParams {
        &self.model.p
    }

    /// The truth vehicle with the factors drawn for it (for
    /// `vehicle_truth.toml`).
    pub fn vehicle_draw(&self) -> &VehicleDraw {
        &self.vehicle_draw
    }

    /// EN 15302 kinematic equivalent conicity at 3 mm amplitude of each
    /// wheelset's contact, `[leading, trailing]`: the given λ_i for linear
    /// contact, else `tan_gamma_e(0.003)` of the contact table's conicity
    /// function (the function behind `conicity_true_i`).
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{Scenario, Simulator};
    /// let mut s = Scenario::paper("tangent-1in30")?;
    /// s.duration_s = 0.01;
    /// assert_eq!(Simulator::new(&s)?.tan_gamma_e_3mm_true(), [0.095, 0.095]);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn tan_gamma_e_3mm_true(&self) -> [f64; 2] {
        self.tan_gamma_e_3mm
    }

    /// The contact table of wheelset `i` (0 leading, 1 trailing); `None`
    /// for linear contact or `i > 1`.
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{Scenario, Simulator};
    /// let mut s = Scenario::paper("curves-s1002-1in40")?;
    /// s.duration_s = 0.01;
    /// let sim = Simulator::new(&s)?;
    /// let table = sim.contact_table(1).expect("profile contact");
    /// let at_3mm = table.equivalent_conicity_fn().tan_gamma_e(0.003);
    /// assert_eq!(sim.tan_gamma_e_3mm_true(), [at_3mm, at_3mm]);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn contact_table(&self, i: usize) -> Option<&ContactTable> {
        self.model.contact.wheelsets.get(i).and_then(|w| w.table())
    }

    /// Number of samples the run produces (t = 0 included).
    pub fn sample_count(&self) -> usize {
        self.samples
    }

    /// The RK4 step actually used (s): the sample period divided by the
    /// number of substeps.
    pub fn substep_s(&self) -> f64 {
        self.substep_s
    }

    /// The track geometry as a recording car delivers it (DESIGN.md §5
    /// `recorded`): the true alignment plus seeded white noise on the
    /// recording grid, over the whole run (both wheelsets, with 10 m margins),
    /// in the record's distances: a feature at true bogie-frame distance s
    /// appears at s (1 + `recording.scale_error`) + `recording.offset_m`
    /// ([`RecordDistanceMap`]), so the record covers the run and its
    /// margins whatever the offset.
    ///
    /// # Errors
    /// As [`record_geometry_mapped`].
    ///
    /// # Example
    /// ```
    /// use models_rail::simulator::{Scenario, Simulator};
    /// let mut s = Scenario::paper("tangent-1in40")?;
    /// s.duration_s = 0.01;
    /// s.recording.offset_m = 25.0;
    /// let rows = Simulator::new(&s)?.recorded_track_geometry()?;
    /// // The run starts at 0 m; the record, 25 m ahead, from 25 − 1.28 − 10 m.
    /// assert_eq!(rows[0].distance_m, 13.75);
    /// # Ok::<(), models_rail::RailError>(())
    /// ```
    pub fn recorded_track_geometry(&self) -> Result<Vec<RecordedGeometryRow>> {
        let (spacing, noise, seed, map) = self.recording;
        // Stream 2 of the scenario seed: a ChaCha20 seed derived from it.
        let mut seeder = ChaCha20Rng::seed_from_u64(seed);
        seeder.set_stream(RECORDING_STREAM);
        let record_seed = rand::Rng::random::<u64>(&mut seeder);
        record_geometry_mapped(
            &self.model.layout,
            self.model.alignment.as_ref(),
            self.range_m.0,
            self.range_m.1,
            spacing,
            noise,
            record_seed,
            map,
        )
    }

    /// Integrates to the next sample and returns it; `None` after the last.
    ///
    /// # Errors
    /// [`RailError::Numerical`] if the state stops being finite (divergence,
    /// e.g. a hunting vehicle growing without bound).
    pub fn next_sample(&mut self) -> Result<Option<Sample>> {
        if self.next_index >= self.samples {
            return Ok(None);
        }
        let k = self.next_index;
        if k > 0 {
            let t0 = (k - 1) as f64 * self.sample_period_s;
            for j in 0..self.substeps {
                self.model
                    .advance(t0 + j as f64 * self.substep_s, &mut self.q, self.substep_s);
            }
            if let Some(i) = self.q.iter().position(|x| !x.is_finite()) {
                return Err(RailError::Numerical {
                    context: "simulator".into(),
                    message: format!(
                        "state {} is not finite at t = {} s",
                        State::ALL[i].csv_name(),
                        k as f64 * self.sample_period_s
                    ),
                });
            }
        }
        self.next_index += 1;
        let t = k as f64 * self.sample_period_s;
        let ev = self.model.evaluate(t, &self.q);
        let v = self.model.speed_mps(t);
        let distance_m = self.model.bogie_distance_m(t);
        let tb = ev.track[2];
        let clean = Measurement {
            accel_wheelset1_mps2: ev.specific_force_mps2[0],
            accel_wheelset2_mps2: ev.specific_force_mps2[1],
            gyro_bogie_radps: self.q[State::DPSIB.index()] - v * tb.kappa_per_m,
            accel_bogie_mps2: ev.specific_force_mps2[2],
        };
        // Fixed draw order: w1, w2, gyro, bogie.
        let mut measurement = Measurement {
            accel_wheelset1_mps2: clean.accel_wheelset1_mps2
                + self.accel_noise.sample(&mut self.rng),
            accel_wheelset2_mps2: clean.accel_wheelset2_mps2
                + self.accel_noise.sample(&mut self.rng),
            gyro_bogie_radps: clean.gyro_bogie_radps + self.gyro_noise.sample(&mut self.rng),
            accel_bogie_mps2: clean.accel_bogie_mps2 + self.accel_noise.sample(&mut self.rng),
        };
        // Sensor biases: on the reading only, not on `clean` (the physical
        // value). Skipped when zero, so a run without them is the run of
        // before bit for bit (even the sign of a zero).
        if self.sensors.has_bias() {
            let b = self.sensors.bias_at(t);
            measurement.accel_wheelset1_mps2 += b[0];
            measurement.accel_wheelset2_mps2 += b[1];
            measurement.gyro_bogie_radps += b[2];
            measurement.accel_bogie_mps2 += b[3];
        }
        let mut amplitude = [0.0; 2];
        let mut conicity = [0.0; 2];
        let mut alignment = [0.0; 2];
        let mut secant = [0.0; 2];
        for i in 0..2 {
            alignment[i] = ev.track[i].y_irr_m;
            let y_rel = self.q[4 * i + 1] - alignment[i];
            amplitude[i] = if self.envelope_over_distance {
                self.envelopes[i].push_at(distance_m, y_rel.abs())
            } else {
                self.envelopes[i].push(y_rel.abs())
            };
            conicity[i] = self.model.contact.true_conicity(i, amplitude[i]);
            secant[i] = self.model.contact.secant_conicity(i, y_rel);
        }
        let mut state = [0.0; N_STATES];
        state[..N_DYNAMIC].copy_from_slice(&self.q);
        state[State::KAPPA.index()] = tb.kappa_per_m;
        state[State::PHI.index()] = tb.phi_rad;
        Ok(Some(Sample {
            time_s: t,
            distance_m,
            speed_mps: v,
            measurement,
            truth: Truth {
                curvature_per_m: tb.kappa_per_m,
                cant_rad: tb.phi_rad,
                conicity_true: conicity,
                tan_gamma_e_3mm_true: self.tan_gamma_e_3mm,
                alignment_m: alignment,
                amplitude_m: amplitude,
                secant_conicity: secant,
                state,
                measurement_clean: clean,
            },
        }))
    }
}

impl Iterator for Simulator {
    type Item = Result<Sample>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.samples - self.next_index;
        (left, Some(left))
    }
}
