//! Where a track-geometry record lies against the vehicle's own distance
//! (issue 21).
//!
//! A recording car locates its alignment record by odometry, the vehicle
//! that measures its own distance does the same, and the two disagree by a
//! metre or two. Convention (shared with the simulator's
//! `[recording] offset_m = d`): a feature at true distance `s` appears in the
//! record at `s + d`, so the estimator must look the record up at `s + d`
//! (at the leading wheelset `s_b + l_w + d`, the trailing `s_b − l_w + d`,
//! as `track_input.rs` does for d = 0). An offset of 1.5 m decorrelates the
//! short wavelengths of the alignment the creep moment acts through
//! (DESIGN.md §3) and biases the conicity; [`search_record_offset`] finds `d`
//! from the data before the filter runs.
//!
//! # Method
//!
//! The record predicts what the sensors should read: the linear half
//! vehicle of DESIGN.md §3 (`vehicle::half_vehicle`, sensors of §2), driven by the
//! record's alignment at both wheelsets, gives each sensor's frequency
//! response, so each predicted signal is the record filtered by it (in
//! distance, at the run's mean speed, on tangent track). Prediction and
//! measurement are band-limited by the same zero-phase filter, and `d` is
//! the shift of the prediction that fits the measurement best: the
//! concentrated log-likelihood `J(d) = −½ Σ_c n_c ln(1 − ρ_c(d)²)` over the
//! sensors and bands `c`, with `ρ_c` the normalised cross-correlation and
//! `n_c` the independent samples of that band (a Gaussian residual of
//! unknown level and a prediction of unknown gain per channel). Coarse grid
//! at the resampling step, then parabolic interpolation; σ of `d` from the
//! curvature of `J` (the Cramér–Rao bound of a delay). Two passes weight
//! each point by the inverse local power of the residual (bursts of flange
//! and contact-jump impacts that the linear model cannot predict).
//!
//! Why a model and which bands (measured, docs/estimator.md "Track-record
//! offset"): correlating the axle-box accelerations directly with `v² y''`
//! of the record, on the idea that the wheelsets follow the rails at long
//! wavelengths, is 2–5 m off. At 250 km/h the bogie's kinematic mode
//! (near 20 m wavelength at λ = 0.18, lightly damped) amplifies the
//! alignment five-fold and turns its phase, and even at 50 m wavelength the
//! wheelsets lag the rails by 0.3–0.6 m. The vehicle model removes that lag,
//! but near the resonance its phase depends steeply on the conicity
//! (0.5 m of `d` per 0.01 of λ), which the search does not know; so the
//! model's conicity is fitted first (`conicity_band_m`, the resonance,
//! where the fit is sharp), and `d` is then taken from bands on either side
//! of the resonance (`offset_bands_m`), where the model's phase barely
//! depends on λ.

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use crate::track::RecordedGeometryRow;
use crate::vehicle::{N_DYNAMIC, State, VehicleParams, half_vehicle};
use crate::{RailError, Result};

/// Number of sensor channels: the two axle boxes, the bogie accelerometer,
/// the bogie gyro.
const N_CHANNELS: usize = 4;

/// Wavenumber step (rad/m) at which the vehicle's frequency response is
/// solved (and interpolated between).
const RESPONSE_STEP_RAD_PER_M: f64 = 0.004;

/// One measurement row as the search needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetSample {
    /// Distance of the bogie centre along the track, by the vehicle's own
    /// odometry (m); non-decreasing from row to row.
    pub distance_m: f64,
    /// Running speed (m/s).
    pub speed_mps: f64,
    /// Axle-box lateral accelerometers of the leading and trailing wheelset
    /// (m/s², DESIGN.md §2).
    pub accel_wheelset_mps2: [f64; 2],
    /// Bogie lateral accelerometer (m/s²); 0 if there is none (a channel
    /// that does not correlate carries no weight).
    pub accel_bogie_mps2: f64,
    /// Bogie yaw-rate gyro (rad/s); 0 if there is none.
    pub gyro_bogie_radps: f64,
}

/// Settings of [`search_record_offset`]; [`OffsetSearch::default`] gives the
/// documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetSearch {
    /// Offsets in `[−range_m, range_m]` are searched (m; default 5).
    pub range_m: f64,
    /// Spacing (m) of the three points about the coarse peak through which
    /// the final parabola is laid (its vertex is the offset, its curvature
    /// gives σ; default 0.05).
    pub resolution_m: f64,
    /// Distance grid both signals are resampled on (m; default 0.25, the
    /// recording grid of DESIGN.md §5).
    pub grid_m: f64,
    /// Wavelengths (m) over which the model's conicity is fitted (default
    /// 10–70 m: the bogie's kinematic resonance for λ ≈ 0.05–0.4).
    pub conicity_band_m: [f64; 2],
    /// Wavelength bands (m) from which the offset is taken (default 4–9 m
    /// and 45–300 m, below and above the resonance).
    pub offset_bands_m: [[f64; 2]; 2],
    /// Conicity of the prediction model: `None` (default) fits it over
    /// `conicity_band_m`; `Some(λ)` uses λ.
    pub conicity: Option<f64>,
    /// Contact-angle ratio c_γ of the prediction model (rad/mm, Δγ ≈ c_γ Δr:
    /// the gravitational stiffness of profiled wheels, as the profile
    /// estimator models it; default 0.083 for S1002/60E1, 0 for a conical
    /// (linear) contact).
    pub contact_angle_ratio_rad_per_mm: f64,
    /// Passes of reweighting by the local residual power (default 2; 0:
    /// none).
    pub reweighting_passes: usize,
    /// Rows slower than this are not used (m/s; default 5).
    pub min_speed_mps: f64,
    /// `resolved` needs at least this effective correlation (default 0.5).
    pub min_correlation: f64,
    /// `resolved` needs at most this standard deviation of the offset (m;
    /// default 0.1).
    pub max_sigma_m: f64,
    /// `resolved` needs at least this much track compared (m; default 300).
    pub min_overlap_m: f64,
}

impl Default for OffsetSearch {
    fn default() -> Self {
        Self {
            range_m: 5.0,
            resolution_m: 0.05,
            grid_m: 0.25,
            conicity_band_m: [10.0, 70.0],
            offset_bands_m: [[4.0, 9.0], [45.0, 300.0]],
            conicity: None,
            contact_angle_ratio_rad_per_mm: 0.083,
            reweighting_passes: 2,
            min_speed_mps: 5.0,
            min_correlation: 0.5,
            max_sigma_m: 0.1,
            min_overlap_m: 300.0,
        }
    }
}

/// What [`search_record_offset`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFound {
    /// The offset `d` (m): look the record up at `s + d`. The best value
    /// found even when not [`resolved`](Self::resolved); use
    /// [`OffsetFound::offset_to_use_m`] for what a caller should apply.
    pub offset_m: f64,
    /// Standard deviation of `offset_m` (m) from the curvature of the
    /// likelihood at its peak (infinite without curvature). It counts the
    /// misfit of the data as noise, not the model's own error (a vehicle
    /// unlike the nominal one, docs/estimator.md).
    pub sigma_m: f64,
    /// Effective correlation at the peak: the single ρ that over all
    /// channels would give the same likelihood.
    pub correlation: f64,
    /// Effective correlation of the highest peak of the likelihood outside
    /// the main lobe, on the search grid (`None` when there is none).
    pub next_peak_correlation: Option<f64>,
    /// Each wheelset's own best offset (m), from its axle box alone.
    pub wheelset_offset_m: [f64; 2],
    /// Conicity of the prediction model, fitted or given (`None` when the
    /// search stopped before fitting it). A by-product, not an estimate of
    /// the wheels' conicity.
    pub model_conicity: Option<f64>,
    /// Length of track compared (m).
    pub overlap_m: f64,
    /// Whether the data place the record: correlation, σ and overlap
    /// within the settings, the peak inside the searched range and above
    /// any other, and the two wheelsets agreeing within 3σ of their
    /// difference + 0.05 m.
    pub resolved: bool,
    /// Why not resolved (empty when resolved), for the caller's warning.
    pub reason: String,
}

/// An offset is applied only when it lies at least this many standard
/// deviations from 0 ([`OffsetFound::offset_to_use_m`]).
pub const OFFSET_SIGNIFICANCE: f64 = 3.0;

impl OffsetFound {
    /// Whether the offset is distinguishable from 0: resolved and at least
    /// [`OFFSET_SIGNIFICANCE`] σ away from it.
    pub fn significant(&self) -> bool {
        self.resolved && self.offset_m.abs() >= OFFSET_SIGNIFICANCE * self.sigma_m
    }

    /// The offset a caller should apply: `offset_m` when
    /// [`significant`](Self::significant), else 0. Below 3σ the data do not
    /// tell the offset from an aligned record, and 0 is the better guess:
    /// on CLI test seed 3101 (S1002/60E1, 160 km/h, 40 s, record aligned)
    /// the search found +0.074 ± 0.038 m, and applying it turned a run on
    /// track (tanγe(3 mm) within 1 %, 5 % of steps flagged) into one that
    /// lost track (the leading wheelset −7 % to −16 %, 21–36 % flagged,
    /// with and without the sensor-bias states). The threshold was chosen
    /// after that run (docs/estimator.md, "Track-record offset").
    ///
    /// # Example
    /// ```
    /// use models_rail::estimator::OffsetFound;
    /// let mut f = OffsetFound {
    ///     offset_m: 1.5, sigma_m: 2.0, correlation: 0.1, next_peak_correlation: Some(0.1),
    ///     wheelset_offset_m: [1.5, -3.0], model_conicity: Some(0.15), overlap_m: 500.0,
    ///     resolved: false, reason: "effective correlation 0.10 below 0.50".into(),
    /// };
    /// assert_eq!(f.offset_to_use_m(), 0.0);
    /// (f.resolved, f.sigma_m) = (true, 0.02);
    /// assert_eq!(f.offset_to_use_m(), 1.5);
    /// f.offset_m = 0.05; // 2.5σ
    /// assert_eq!(f.offset_to_use_m(), 0.0);
    /// ```
    pub fn offset_to_use_m(&self) -> f64 {
        if self.significant() {
            self.offset_m
        } else {
            0.0
        }
    }
}

/// Finds the offset `d` of a track-geometry record against the vehicle's
/// distance (a feature at distance `s` sits in the record at `s + d`): the
/// shift at which the sensor signals the record predicts through the
/// nominal `vehicle` fit the measured ones best (module docs). `rows` and
/// `record` need not cover the same stretch (only their overlap is used);
/// the record should reach `range_m` beyond the run at both ends.
///
/// # Errors
/// [`RailError::InvalidParameter`] for empty input, non-finite values,
/// distances that decrease (rows) or do not increase (record), negative
/// speeds, an invalid vehicle, or settings out of range
/// (`record_offset.*`). Data that cannot place the record (no overlap, a
/// short run, perfect track) is not an error: the result is then not
/// resolved and says why.
///
/// # Example
/// ```
/// use models_rail::estimator::{OffsetSample, OffsetSearch, search_record_offset};
/// use models_rail::simulator::{Scenario, Simulator};
/// use models_rail::track::RecordedGeometryRow;
/// let mut scenario = Scenario::paper("tangent-1in40")?;
/// scenario.duration_s = 20.0;
/// let sim = Simulator::new(&scenario)?;
/// let vehicle = *sim.vehicle();
/// // The record as a recording car located it, 1.2 m ahead.
/// let record: Vec<RecordedGeometryRow> = sim
///     .recorded_track_geometry()?
///     .into_iter()
///     .map(|r| RecordedGeometryRow { distance_m: r.distance_m + 1.2, ..r })
///     .collect();
/// let rows = sim
///     .map(|s| {
///         let s = s?;
///         let m = s.measurement;
///         Ok(OffsetSample {
///             distance_m: s.distance_m,
///             speed_mps: scenario.speed_mps,
///             accel_wheelset_mps2: [m.accel_wheelset1_mps2, m.accel_wheelset2_mps2],
///             accel_bogie_mps2: m.accel_bogie_mps2,
///             gyro_bogie_radps: m.gyro_bogie_radps,
///         })
///     })
///     .collect::<Result<Vec<_>, models_rail::RailError>>()?;
/// // Linear (conical) contact in this scenario: no contact-angle stiffness.
/// let settings = OffsetSearch { contact_angle_ratio_rad_per_mm: 0.0, ..OffsetSearch::default() };
/// let found = search_record_offset(&rows, &record, &vehicle, &settings)?;
/// assert!(found.resolved, "{}", found.reason);
/// assert!((found.offset_m - 1.2).abs() < 0.1);
/// # Ok::<(), models_rail::RailError>(())
/// ```
pub fn search_record_offset(
    rows: &[OffsetSample],
    record: &[RecordedGeometryRow],
    vehicle: &VehicleParams,
    settings: &OffsetSearch,
) -> Result<OffsetFound> {
    check_settings(settings)?;
    check_rows(rows)?;
    check_record(record)?;
    vehicle.validate()?;
    let dx = settings.grid_m;
    let unresolved = |reason: String, overlap_m: f64| OffsetFound {
        offset_m: 0.0,
        sigma_m: f64::INFINITY,
        correlation: 0.0,
        next_peak_correlation: None,
        wheelset_offset_m: [0.0; 2],
        model_conicity: settings.conicity,
        overlap_m,
        resolved: false,
        reason,
    };
    let bands: Vec<Band> = std::iter::once(settings.conicity_band_m)
        .chain(settings.offset_bands_m)
        .map(|[lo, hi]| Band::new(lo, hi))
        .collect();
    let Some((m0, channels)) = measurement_grid(rows, settings) else {
        return Ok(unresolved(
            "fewer than two grid points of rows above the minimum speed".into(),
            0.0,
        ));
    };
    // Only the record near the run is used (a record may cover a whole
    // line): the run and the searched range. The record's own filter
    // margin (below) then falls inside the measurement's.
    let reach_m = settings.range_m + 4.0 * dx;
    let window = (
        m0 as f64 * dx - reach_m,
        (m0 + channels[0].len() as i64) as f64 * dx + reach_m,
    );
    let Some((r0, rec)) = record_grid(record, dx, window) else {
        return Ok(unresolved(
            "the record does not overlap the run".into(),
            0.0,
        ));
    };
    let speed = mean_speed(rows, settings);

    // Per band: its own taper (half its longest wavelength) and a margin of
    // one longest wavelength at each end of each signal that is not
    // compared, where the filter sees the signal's end.
    let longest = bands.iter().map(Band::max_wavelength_m).fold(0.0, f64::max);
    let len =
        (channels[0].len().max(rec.len()) + 2 * (longest / dx).ceil() as usize).next_power_of_two();
    let spectra = Spectra::new(len, dx);
    let n_m = channels[0].len();
    let ranges: Vec<(usize, usize)> = bands
        .iter()
        .map(|b| {
            let edge = (b.max_wavelength_m() / dx).ceil() as i64;
            let reach = (settings.range_m / dx).ceil() as i64 + 2;
            // Record index of measurement index k is k + (m0 − r0) at d = 0;
            // the record must cover the whole searched range.
            let shift = m0 - r0;
            let lo = edge.max(edge + reach - shift);
            let hi = (n_m as i64 - edge).min(rec.len() as i64 - edge - reach - shift);
            (lo.max(0) as usize, hi.max(0) as usize)
        })
        .collect();
    let compared = |b: usize| ranges[b].1.saturating_sub(ranges[b].0) as f64 * dx;
    let overlap_m = compared(1).min(compared(2));
    if (0..bands.len()).any(|b| compared(b) < bands[b].max_wavelength_m()) {
        return Ok(unresolved(
            format!(
                "the record and the run overlap by only {overlap_m:.0} m beyond the filters' margins (one longest wavelength at each end)"
            ),
            overlap_m,
        ));
    }
    let mut rec_spectra = Vec::with_capacity(bands.len());
    let mut measured: Vec<Vec<Vec<f64>>> = Vec::with_capacity(bands.len());
    for b in &bands {
        let taper = (0.5 * b.max_wavelength_m() / dx).ceil() as usize;
        rec_spectra.push(spectra.forward(&rec, taper));
        let gain = spectra.filter(b, |w| b.gain(w).into());
        measured.push(
            channels
                .iter()
                .map(|c| {
                    let s = spectra.forward(c, taper);
                    spectra.inverse(&s, n_m, &gain)
                })
                .collect(),
        );
    }
    let predict = |band: usize, conicity: f64| -> Result<Vec<Vec<f64>>> {
        let model = Response::new(
            vehicle,
            speed,
            conicity,
            settings.contact_angle_ratio_rad_per_mm,
        )?;
        let b = &bands[band];
        let lw = vehicle.l_w_m;
        // The vehicle's response is smooth in Ω (its sharpest feature, the
        // kinematic resonance, is ≳ 0.03 rad/m wide): solved every
        // `RESPONSE_STEP` and interpolated linearly, the wheelsets' phase
        // factors exact at every bin; one response serves all channels.
        let (w_lo, w_hi) = b.support_rad_per_m();
        let steps = ((w_hi - w_lo) / RESPONSE_STEP_RAD_PER_M).ceil().max(1.0) as usize;
        let step = (w_hi - w_lo) / steps as f64;
        let table: Vec<[[Complex<f64>; 2]; N_CHANNELS]> = (0..=steps)
            .map(|j| model.at(speed * (w_lo + j as f64 * step)))
            .collect();
        let per_bin = spectra.filter_many(b, |w| {
            let x = ((w - w_lo) / step).clamp(0.0, steps as f64);
            let j = (x.floor() as usize).min(steps.saturating_sub(1));
            let f = x - j as f64;
            let h: [[Complex<f64>; 2]; N_CHANNELS] = std::array::from_fn(|c| {
                std::array::from_fn(|i| {
                    table[j][c][i] * (1.0 - f) + table[(j + 1).min(steps)][c][i] * f
                })
            });
            let lead = Complex::from_polar(1.0, w * lw);
            let trail = Complex::from_polar(1.0, -w * lw);
            h.map(|[h1, h2]| (h1 * lead + h2 * trail) * b.gain(w))
        });
        Ok((0..N_CHANNELS)
            .map(|c| {
                let filter: Vec<Complex<f64>> = per_bin.iter().map(|h| h[c]).collect();
                spectra.inverse(&rec_spectra[band], rec.len(), &filter)
            })
            .collect())
    };
    let ctx = Compared {
        measured,
        ranges: ranges.clone(),
        n_eff_per_m: bands
            .iter()
            .map(|b| b.bandwidth_rad_per_m() / std::f64::consts::PI)
            .collect(),
        first: (m0 - r0) as f64,
        half_window: bands
            .iter()
            .map(|b| ((0.5 * b.max_wavelength_m() / dx).ceil() as usize).max(1))
            .collect(),
        dx,
    };
    let n_coarse = (settings.range_m / dx).floor() as i64;
    let coarse_grid: Vec<f64> = (-n_coarse..=n_coarse).map(|j| j as f64 * dx).collect();
    let all_channels: Vec<usize> = (0..N_CHANNELS).collect();

    // 1. The model's conicity: best likelihood over the conicity band.
    let model_conicity = match settings.conicity {
        Some(c) => c,
        None => {
            let score = |log_c: f64| -> Result<f64> {
                let pred = predict(0, log_c.exp())?;
                let l = ctx.likelihood(&[0], std::slice::from_ref(&pred), &all_channels);
                // Every other point of the coarse grid: the band's main
                // lobe is metres wide.
                Ok(coarse_grid
                    .iter()
                    .step_by(2)
                    .map(|&d| l.eval(d))
                    .fold(f64::NEG_INFINITY, f64::max))
            };
            // Log grid over 0.03–0.6 in steps of 25 %, then golden section
            // to 0.5 %.
            let grid: Vec<f64> = (0..=13)
                .map(|k| (0.03f64).ln() + k as f64 * 1.25f64.ln())
                .collect();
            let mut scores = Vec::with_capacity(grid.len());
            for &g in &grid {
                scores.push(score(g)?);
            }
            let k = argmax(&scores);
            let lo = grid[k.saturating_sub(1)];
            let hi = grid[(k + 1).min(grid.len() - 1)];
            golden_max(score, lo, hi, 0.005)?.0.exp()
        }
    };

    // 2. The offset from the offset bands at that conicity.
    let short = predict(1, model_conicity)?;
    let long = predict(2, model_conicity)?;
    let preds = [short, long];
    let mut both = ctx.likelihood(&[1, 2], &preds, &all_channels);
    let all = [true; N_CHANNELS];
    let search = |l: &Likelihood<'_>, use_channel: &[bool; N_CHANNELS]| {
        peak(
            |d| l.eval_channels(d, use_channel),
            &coarse_grid,
            settings.resolution_m,
        )
    };
    let (mut d_hat, mut j_hat, mut sigma_m, mut coarse) = search(&both, &all);
    for _ in 0..settings.reweighting_passes {
        both.reweight(d_hat);
        (d_hat, j_hat, sigma_m, coarse) = search(&both, &all);
    }
    let correlation = both.effective_correlation(j_hat);

    let mut wheelset_offset_m = [0.0; 2];
    let mut wheelset_sigma_m = [f64::INFINITY; 2];
    for i in 0..2 {
        let mut mask = [false; N_CHANNELS];
        mask[i] = true;
        let (d, _, s, _) = search(&both, &mask);
        wheelset_offset_m[i] = d;
        wheelset_sigma_m[i] = s;
    }

    let next_peak = next_peak(&coarse);

    let mut reasons = Vec::new();
    if correlation < settings.min_correlation {
        reasons.push(format!(
            "effective correlation {correlation:.2} below {:.2}",
            settings.min_correlation
        ));
    }
    if sigma_m.is_nan() || sigma_m > settings.max_sigma_m {
        reasons.push(format!(
            "σ of the offset {sigma_m:.3} m above {:.3} m",
            settings.max_sigma_m
        ));
    }
    if overlap_m < settings.min_overlap_m {
        reasons.push(format!(
            "only {overlap_m:.0} m of track compared (need {:.0} m)",
            settings.min_overlap_m
        ));
    }
    if d_hat.abs() > settings.range_m - dx {
        reasons.push(format!(
            "peak at the end of the searched range ({d_hat:+.2} m)"
        ));
    }
    if next_peak.is_some_and(|j| j >= j_hat) {
        reasons.push("a second peak as high as the first".into());
    }
    let spread = (wheelset_sigma_m[0].powi(2) + wheelset_sigma_m[1].powi(2)).sqrt();
    let disagreement = (wheelset_offset_m[0] - wheelset_offset_m[1]).abs();
    if disagreement.is_nan() || disagreement > 3.0 * spread + 0.05 {
        reasons.push(format!(
            "the wheelsets disagree ({:+.2} m, {:+.2} m)",
            wheelset_offset_m[0], wheelset_offset_m[1]
        ));
    }
    Ok(OffsetFound {
        offset_m: d_hat,
        sigma_m,
        correlation,
        next_peak_correlation: next_peak.map(|j| both.effective_correlation(j)),
        wheelset_offset_m,
        model_conicity: Some(model_conicity),
        overlap_m,
        resolved: reasons.is_empty(),
        reason: reasons.join("; "),
    })
}

/// The band-passed measurements and where they are compared.
struct Compared {
    /// `[band][channel]` over the whole measurement grid.
    measured: Vec<Vec<Vec<f64>>>,
    /// Per band, the measurement grid points compared.
    ranges: Vec<(usize, usize)>,
    /// Per band, independent samples per metre (noise bandwidth / π).
    n_eff_per_m: Vec<f64>,
    /// Record grid index of measurement index 0 at d = 0.
    first: f64,
    /// Per band, the half-window (points) of the local residual power.
    half_window: Vec<usize>,
    dx: f64,
}

impl Compared {
    /// The likelihood over bands `band_ids` (predictions `preds[k][channel]`
    /// for `band_ids[k]`) and channels `channel_ids`.
    fn likelihood<'a>(
        &'a self,
        band_ids: &[usize],
        preds: &'a [Vec<Vec<f64>>],
        channel_ids: &[usize],
    ) -> Likelihood<'a> {
        let mut terms = Vec::new();
        for (&b, pred) in band_ids.iter().zip(preds) {
            let (lo, hi) = self.ranges[b];
            for &c in channel_ids {
                let n_eff = (hi - lo) as f64 * self.dx * self.n_eff_per_m[b];
                terms.push(Term {
                    m: &self.measured[b][c][lo..hi],
                    p: &pred[c],
                    first: lo as f64 + self.first,
                    n_eff,
                    n_eff_unweighted: n_eff,
                    w: vec![1.0; hi - lo],
                    channel: c,
                    half_window: self.half_window[b],
                });
            }
        }
        Likelihood { terms, dx: self.dx }
    }
}

/// One channel of one band in the likelihood.
struct Term<'a> {
    /// Band-passed measurement over the compared grid points.
    m: &'a [f64],
    /// Band-passed prediction over the whole record grid.
    p: &'a [f64],
    /// Record grid index (fractional) of `m[0]` at d = 0.
    first: f64,
    /// Independent samples in this band over the compared track (with the
    /// weights).
    n_eff: f64,
    /// The same without weights.
    n_eff_unweighted: f64,
    /// Weight of each compared point (inverse local residual power
    /// relative to its median, at most 1; 1 before reweighting).
    w: Vec<f64>,
    /// Sensor channel.
    channel: usize,
    /// Half-window (points) of the local residual power.
    half_window: usize,
}

/// The concentrated log-likelihood of an offset (module docs).
struct Likelihood<'a> {
    terms: Vec<Term<'a>>,
    dx: f64,
}

impl Likelihood<'_> {
    /// Normalised cross-correlation of one term at offset `d_m`.
    fn correlation(&self, t: &Term<'_>, d_m: f64) -> f64 {
        let x0 = t.first + d_m / self.dx;
        let (mut num, mut mm, mut pp) = (0.0, 0.0, 0.0);
        let whole = x0.round();
        if (x0 - whole).abs() < 1e-9 {
            // On the grid: no interpolation.
            let start = whole as usize;
            for (k, (&a, &w)) in t.m.iter().zip(&t.w).enumerate() {
                let p = t.p[start + k];
                num += w * a * p;
                mm += w * a * a;
                pp += w * p * p;
            }
        } else {
            for (k, (&a, &w)) in t.m.iter().zip(&t.w).enumerate() {
                let p = cubic(t.p, x0 + k as f64);
                num += w * a * p;
                mm += w * a * a;
                pp += w * p * p;
            }
        }
        if mm > 0.0 && pp > 0.0 {
            num / (mm * pp).sqrt()
        } else {
            0.0
        }
    }

    /// `J(d) = −½ Σ n ln(1 − ρ₊²)`, ρ₊ the correlation where positive.
    fn eval(&self, d_m: f64) -> f64 {
        self.eval_channels(d_m, &[true; N_CHANNELS])
    }

    /// [`Likelihood::eval`] over the channels marked in `use_channel`.
    fn eval_channels(&self, d_m: f64, use_channel: &[bool; N_CHANNELS]) -> f64 {
        self.terms
            .iter()
            .filter(|t| use_channel[t.channel])
            .map(|t| {
                let r = self.correlation(t, d_m).clamp(0.0, 1.0 - 1e-12);
                -0.5 * t.n_eff * (1.0 - r * r).ln()
            })
            .sum()
    }

    /// Weights every compared point by the inverse of the local power of
    /// the residual at offset `d_m` (relative to its median, at most 1):
    /// the likelihood of a residual whose level varies along the track, so
    /// that the bursts of flange and contact-jump impacts, which the linear
    /// model cannot predict, do not decide the offset.
    fn reweight(&mut self, d_m: f64) {
        let dx = self.dx;
        for t in &mut self.terms {
            let x0 = t.first + d_m / dx;
            let p: Vec<f64> = (0..t.m.len()).map(|k| cubic(t.p, x0 + k as f64)).collect();
            let (mp, pp) =
                t.m.iter()
                    .zip(&p)
                    .fold((0.0, 0.0), |(a, b), (m, p)| (a + m * p, b + p * p));
            let gain = if pp > 0.0 { mp / pp } else { 0.0 };
            let e2: Vec<f64> =
                t.m.iter()
                    .zip(&p)
                    .map(|(m, p)| (m - gain * p).powi(2))
                    .collect();
            // Running mean of e² over ±half_window.
            let n = e2.len();
            let mut prefix = vec![0.0; n + 1];
            for k in 0..n {
                prefix[k + 1] = prefix[k] + e2[k];
            }
            let local: Vec<f64> = (0..n)
                .map(|k| {
                    let a = k.saturating_sub(t.half_window);
                    let b = (k + t.half_window + 1).min(n);
                    (prefix[b] - prefix[a]) / (b - a) as f64
                })
                .collect();
            let mut sorted = local.clone();
            sorted.sort_by(f64::total_cmp);
            let median = sorted[n / 2];
            if median.is_nan() || median <= 0.0 {
                continue;
            }
            t.w = local
                .iter()
                .map(|&l| if l > median { median / l } else { 1.0 })
                .collect();
            let (s1, s2) = t.w.iter().fold((0.0, 0.0), |(a, b), w| (a + w, b + w * w));
            t.n_eff = t.n_eff_unweighted * s1 * s1 / (n as f64 * s2);
        }
    }

    /// The single correlation that gives likelihood `j` over all terms.
    fn effective_correlation(&self, j: f64) -> f64 {
        let n: f64 = self.terms.iter().map(|t| t.n_eff).sum();
        if n > 0.0 {
            (1.0 - (-2.0 * j / n).exp()).max(0.0).sqrt()
        } else {
            0.0
        }
    }
}

/// The maximum of `f` near the best point of `grid` (uniform): the vertex
/// of the parabola through that point and its neighbours, then of the one
/// through the vertex and ± `h`, whose curvature gives σ = 1/√(−J'').
/// Returns the offset, `f` there, σ and `f` on the grid.
fn peak(f: impl Fn(f64) -> f64, grid: &[f64], h: f64) -> (f64, f64, f64, Vec<f64>) {
    let values: Vec<f64> = grid.iter().map(|&d| f(d)).collect();
    let k = argmax(&values);
    let mut d = grid[k];
    if k > 0 && k + 1 < values.len() {
        d += vertex(
            values[k - 1],
            values[k],
            values[k + 1],
            grid[k + 1] - grid[k],
        );
    }
    let (lo, mid, hi) = (f(d - h), f(d), f(d + h));
    let curvature = -(hi - 2.0 * mid + lo) / (h * h);
    if curvature > 0.0 {
        let d2 = d + vertex(lo, mid, hi, h);
        (d2, f(d2), curvature.sqrt().recip(), values)
    } else {
        (d, mid, f64::INFINITY, values)
    }
}

/// The highest of `values` outside the main lobe around their maximum
/// (from the maximum down to the nearest local minimum on either side);
/// `None` when the lobe covers them all.
fn next_peak(values: &[f64]) -> Option<f64> {
    let k = argmax(values);
    let mut left = k;
    while left > 0 && values[left - 1] < values[left] {
        left -= 1;
    }
    let mut right = k;
    while right + 1 < values.len() && values[right + 1] < values[right] {
        right += 1;
    }
    values
        .iter()
        .enumerate()
        .filter(|(j, _)| *j < left || *j > right)
        .map(|(_, &v)| v)
        .max_by(f64::total_cmp)
}

/// Index of the largest value (the first of equals; 0 for none).
fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (k, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = k;
        }
    }
    best
}

/// Catmull–Rom interpolation of `y` at fractional index `x` (clamped to
/// the ends).
fn cubic(y: &[f64], x: f64) -> f64 {
    let n = y.len() as i64;
    let i = x.floor() as i64;
    let t = x - i as f64;
    let at = |j: i64| y[j.clamp(0, n - 1) as usize];
    let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
    p1 + 0.5
        * t
        * (p2 - p0 + t * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + t * (3.0 * (p1 - p2) + p3 - p0)))
}

/// Offset of the vertex of the parabola through `(−h, a)`, `(0, b)`,
/// `(h, c)` from the middle point, clamped to ±h (0 without curvature).
fn vertex(a: f64, b: f64, c: f64, h: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        (0.5 * h * (a - c) / den).clamp(-h, h)
    } else {
        0.0
    }
}

/// Golden-section search for the maximum of a fallible `f` on `[lo, hi]`.
fn golden_max(
    f: impl Fn(f64) -> Result<f64>,
    mut lo: f64,
    mut hi: f64,
    tol: f64,
) -> Result<(f64, f64)> {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1)?, f(x2)?);
    while hi - lo > tol {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2)?;
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1)?;
        }
    }
    Ok(if f1 > f2 { (x1, f1) } else { (x2, f2) })
}

/// A pass band in wavenumber (rad/m), with raised-cosine shoulders one
/// octave wide centred on each edge (gain 1/2 at the edges).
struct Band {
    lo: f64,
    hi: f64,
}

impl Band {
    fn new(min_wavelength_m: f64, max_wavelength_m: f64) -> Self {
        let tau = 2.0 * std::f64::consts::PI;
        Self {
            lo: tau / max_wavelength_m,
            hi: tau / min_wavelength_m,
        }
    }

    /// The longest wavelength the band passes at all (m).
    fn max_wavelength_m(&self) -> f64 {
        2.0 * std::f64::consts::PI / (self.lo * std::f64::consts::FRAC_1_SQRT_2)
    }

    /// The wavenumbers (rad/m) where the gain is not zero.
    fn support_rad_per_m(&self) -> (f64, f64) {
        (
            self.lo * std::f64::consts::FRAC_1_SQRT_2,
            self.hi * std::f64::consts::SQRT_2,
        )
    }

    /// `∫ gain² dΩ` (rad/m): the noise bandwidth.
    fn bandwidth_rad_per_m(&self) -> f64 {
        let (a, b) = (
            self.lo * std::f64::consts::FRAC_1_SQRT_2,
            self.hi * std::f64::consts::SQRT_2,
        );
        let n = 2000;
        let h = (b - a) / n as f64;
        (0..n)
            .map(|k| {
                let g = self.gain(a + (k as f64 + 0.5) * h);
                g * g * h
            })
            .sum()
    }

    fn gain(&self, omega: f64) -> f64 {
        // log2 distance from each edge, shoulders of ±1/2 octave.
        let shoulder = |x: f64| {
            if x <= -0.5 {
                0.0
            } else if x >= 0.5 {
                1.0
            } else {
                0.5 + 0.5 * (std::f64::consts::PI * x).sin()
            }
        };
        if omega <= 0.0 {
            return 0.0;
        }
        shoulder((omega / self.lo).log2()) * shoulder((self.hi / omega).log2())
    }
}

/// FFTs of one length on a grid of spacing `dx`.
struct Spectra {
    len: usize,
    dx: f64,
    forward: std::sync::Arc<dyn rustfft::Fft<f64>>,
    inverse: std::sync::Arc<dyn rustfft::Fft<f64>>,
}

impl Spectra {
    fn new(len: usize, dx: f64) -> Self {
        let mut planner = FftPlanner::new();
        Self {
            len,
            dx,
            forward: planner.plan_fft_forward(len),
            inverse: planner.plan_fft_inverse(len),
        }
    }

    fn d_omega(&self) -> f64 {
        2.0 * std::f64::consts::PI / (self.len as f64 * self.dx)
    }

    /// The spectrum of `x` with its linear trend removed, its ends tapered
    /// over `taper` points and zeros after it.
    fn forward(&self, x: &[f64], taper: usize) -> Vec<Complex<f64>> {
        let n = x.len();
        let nf = n as f64;
        let mean_k = (nf - 1.0) / 2.0;
        let mean_x = x.iter().sum::<f64>() / nf;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (k, &v) in x.iter().enumerate() {
            let dk = k as f64 - mean_k;
            sxy += dk * (v - mean_x);
            sxx += dk * dk;
        }
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let taper = taper.min(n / 2).max(1);
        let mut buf = vec![Complex::new(0.0, 0.0); self.len];
        for (k, &v) in x.iter().enumerate() {
            let from_end = k.min(n - 1 - k);
            let w = if from_end < taper {
                0.5 - 0.5 * (std::f64::consts::PI * from_end as f64 / taper as f64).cos()
            } else {
                1.0
            };
            buf[k] = Complex::new(w * (v - mean_x - slope * (k as f64 - mean_k)), 0.0);
        }
        self.forward.process(&mut buf);
        buf
    }

    /// `f(Ω)` at the bins 0..=len/2 inside `band`, zero outside.
    fn filter(&self, band: &Band, f: impl Fn(f64) -> Complex<f64>) -> Vec<Complex<f64>> {
        self.filter_many(band, |w| [f(w)])
            .into_iter()
            .map(|[h]| h)
            .collect()
    }

    /// [`Spectra::filter`] for `K` filters at once.
    fn filter_many<const K: usize>(
        &self,
        band: &Band,
        f: impl Fn(f64) -> [Complex<f64>; K],
    ) -> Vec<[Complex<f64>; K]> {
        (0..=self.len / 2)
            .map(|k| {
                let w = k as f64 * self.d_omega();
                if band.gain(w) > 0.0 {
                    f(w)
                } else {
                    [Complex::new(0.0, 0.0); K]
                }
            })
            .collect()
    }

    /// The first `n` points of the signal of spectrum `spectrum` filtered by
    /// `filter` (bins 0..=len/2; the negative wavenumbers get its
    /// conjugate, so the output is real).
    fn inverse(&self, spectrum: &[Complex<f64>], n: usize, filter: &[Complex<f64>]) -> Vec<f64> {
        let len = self.len;
        let mut buf = vec![Complex::new(0.0, 0.0); len];
        for k in 0..=len / 2 {
            let g = filter[k] / len as f64;
            buf[k] = spectrum[k] * g;
            if k > 0 && k < len - k {
                buf[len - k] = spectrum[len - k] * g.conj();
            }
        }
        self.inverse.process(&mut buf);
        buf[..n].iter().map(|c| c.re).collect()
    }
}

/// The frequency response of the linear half vehicle (DESIGN.md §3,
/// `vehicle::half_vehicle`) from the alignment at each wheelset to each sensor of
/// DESIGN.md §2 on tangent track, in distance units: the accelerometers
/// over v² (ÿ/v², 1/m) and the gyro over v (ψ̇_b/v, rad/m).
struct Response {
    a: [[f64; N_DYNAMIC]; N_DYNAMIC],
    b: [[f64; 2]; N_DYNAMIC],
    speed_mps: f64,
}

impl Response {
    fn new(
        vehicle: &VehicleParams,
        speed_mps: f64,
        conicity: f64,
        contact_angle_ratio_rad_per_mm: f64,
    ) -> Result<Self> {
        let am = half_vehicle::state_matrix(vehicle, speed_mps, [conicity; 2])?;
        let bm = half_vehicle::irregularity_input_matrix(vehicle, speed_mps, [conicity; 2])?;
        let mut a = [[0.0; N_DYNAMIC]; N_DYNAMIC];
        let mut b = [[0.0; 2]; N_DYNAMIC];
        for r in 0..N_DYNAMIC {
            for c in 0..N_DYNAMIC {
                a[r][c] = am[(r, c)];
            }
            for c in 0..2 {
                b[r][c] = bm[(r, c)];
            }
        }
        // Contact-angle (gravitational) stiffness of profiled wheels, as the
        // profile estimator has it (docs/estimator.md, "Profiled contact"):
        // F = −(W/2 − f23/r0) c_γ Δr(y_w − y_irr), Δr ≈ 2 λ (y_w − y_irr).
        let k_g = (0.5 * vehicle.axle_load_n() - vehicle.f23_nm / vehicle.r0_m)
            * contact_angle_ratio_rad_per_mm
            * 1e3
            * 2.0
            * conicity;
        for (i, (dy, y)) in [(State::DYW1, State::YW1), (State::DYW2, State::YW2)]
            .into_iter()
            .enumerate()
        {
            a[dy.index()][y.index()] -= k_g / vehicle.m_w_kg;
            b[dy.index()][i] += k_g / vehicle.m_w_kg;
        }
        Ok(Self { a, b, speed_mps })
    }

    /// `h[c][j]`: sensor c (a_w1, a_w2, a_b, ω_b, in distance units) per
    /// unit alignment at wheelset j, at angular frequency `omega` (rad/s):
    /// `X = (iω − A)⁻¹ B`, accelerations `iω X` at the velocity rows, the
    /// gyro `X` at the yaw-rate row.
    fn at(&self, omega: f64) -> [[Complex<f64>; 2]; N_CHANNELS] {
        const N: usize = N_DYNAMIC;
        let zero = Complex::new(0.0, 0.0);
        let io = Complex::new(0.0, omega);
        let mut m = [[zero; N + 2]; N];
        for (r, row) in m.iter_mut().enumerate() {
            for (entry, &a) in row.iter_mut().zip(&self.a[r]) {
                *entry = Complex::new(-a, 0.0);
            }
            row[r] += io;
            row[N] = Complex::new(self.b[r][0], 0.0);
            row[N + 1] = Complex::new(self.b[r][1], 0.0);
        }
        // Gaussian elimination with partial pivoting; (iω − A) is regular
        // for ω > 0 on a stable vehicle (a zero pivot leaves a zero).
        for col in 0..N {
            let mut piv = col;
            for r in col + 1..N {
                if m[r][col].norm() > m[piv][col].norm() {
                    piv = r;
                }
            }
            m.swap(col, piv);
            let d = m[col][col];
            if d.norm() == 0.0 {
                continue;
            }
            let pivot_row = m[col];
            for row in m.iter_mut().skip(col + 1) {
                let f = row[col] / d;
                if f.norm() == 0.0 {
                    continue;
                }
                for (entry, &p) in row.iter_mut().zip(&pivot_row).skip(col) {
                    *entry -= f * p;
                }
            }
        }
        let mut x = [[zero; 2]; N];
        for r in (0..N).rev() {
            for j in 0..2 {
                let mut s = m[r][N + j];
                for c in r + 1..N {
                    s -= m[r][c] * x[c][j];
                }
                x[r][j] = if m[r][r].norm() > 0.0 {
                    s / m[r][r]
                } else {
                    zero
                };
            }
        }
        let v = self.speed_mps;
        let acc = |r: State| {
            [
                io * x[r.index()][0] / (v * v),
                io * x[r.index()][1] / (v * v),
            ]
        };
        let gyro = [
            x[State::DPSIB.index()][0] / v,
            x[State::DPSIB.index()][1] / v,
        ];
        [acc(State::DYW1), acc(State::DYW2), acc(State::DYB), gyro]
    }
}

/// Mean speed of the rows used (m/s).
fn mean_speed(rows: &[OffsetSample], s: &OffsetSearch) -> f64 {
    let (sum, n) = rows
        .iter()
        .filter(|r| r.speed_mps >= s.min_speed_mps)
        .fold((0.0, 0usize), |(a, n), r| (a + r.speed_mps, n + 1));
    sum / n.max(1) as f64
}

/// The sensors in distance units (accelerometers over v², the gyro over v)
/// on the grid of multiples of `grid_m` (bin averages; empty bins
/// interpolated): the first grid index and the channels. `None` when fewer
/// than two rows are fast enough.
fn measurement_grid(
    rows: &[OffsetSample],
    s: &OffsetSearch,
) -> Option<(i64, [Vec<f64>; N_CHANNELS])> {
    let dx = s.grid_m;
    let used: Vec<&OffsetSample> = rows
        .iter()
        .filter(|r| r.speed_mps >= s.min_speed_mps)
        .collect();
    if used.len() < 2 {
        return None;
    }
    let k0 = (used[0].distance_m / dx).round() as i64;
    let k1 = (used[used.len() - 1].distance_m / dx).round() as i64;
    let n = usize::try_from(k1 - k0 + 1).ok()?;
    if n < 2 {
        return None;
    }
    let mut sum: [Vec<f64>; N_CHANNELS] = std::array::from_fn(|_| vec![0.0; n]);
    let mut count = vec![0u32; n];
    for r in used {
        let k = ((r.distance_m / dx).round() as i64 - k0) as usize;
        let v = r.speed_mps;
        let values = [
            r.accel_wheelset_mps2[0] / (v * v),
            r.accel_wheelset_mps2[1] / (v * v),
            r.accel_bogie_mps2 / (v * v),
            r.gyro_bogie_radps / v,
        ];
        for (series, value) in sum.iter_mut().zip(values) {
            series[k] += value;
        }
        count[k] += 1;
    }
    let filled: Vec<usize> = (0..n).filter(|&k| count[k] > 0).collect();
    for series in &mut sum {
        for &k in &filled {
            series[k] /= f64::from(count[k]);
        }
        for w in filled.windows(2) {
            let (a, b) = (w[0], w[1]);
            for k in a + 1..b {
                let t = (k - a) as f64 / (b - a) as f64;
                series[k] = (1.0 - t) * series[a] + t * series[b];
            }
        }
    }
    Some((k0, sum))
}

/// The record's alignment on the grid of multiples of `dx` inside its
/// range and `window` (m), linearly interpolated: the first grid index and
/// the series. `None` for fewer than three points.
fn record_grid(
    record: &[RecordedGeometryRow],
    dx: f64,
    window: (f64, f64),
) -> Option<(i64, Vec<f64>)> {
    let first = record.first()?.distance_m.max(window.0);
    let last = record.last()?.distance_m.min(window.1);
    let k0 = (first / dx).ceil() as i64;
    let k1 = (last / dx).floor() as i64;
    if k1 - k0 < 2 {
        return None;
    }
    let mut j = record
        .partition_point(|r| r.distance_m < k0 as f64 * dx)
        .saturating_sub(1)
        .min(record.len() - 2);
    let values = (k0..=k1)
        .map(|k| {
            let s = k as f64 * dx;
            while j + 2 < record.len() && record[j + 1].distance_m < s {
                j += 1;
            }
            let (a, b) = (&record[j], &record[j + 1]);
            let t = ((s - a.distance_m) / (b.distance_m - a.distance_m)).clamp(0.0, 1.0);
            (1.0 - t) * a.alignment_m + t * b.alignment_m
        })
        .collect();
    Some((k0, values))
}

fn check_settings(s: &OffsetSearch) -> Result<()> {
    for (field, v) in [
        ("record_offset.range_m", s.range_m),
        ("record_offset.resolution_m", s.resolution_m),
        ("record_offset.grid_m", s.grid_m),
        ("record_offset.max_sigma_m", s.max_sigma_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RailError::invalid(
                field,
                format!("must be positive, got {v}"),
            ));
        }
    }
    for (field, v) in [
        ("record_offset.min_speed_mps", s.min_speed_mps),
        ("record_offset.min_overlap_m", s.min_overlap_m),
        (
            "record_offset.contact_angle_ratio_rad_per_mm",
            s.contact_angle_ratio_rad_per_mm,
        ),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(RailError::invalid(
                field,
                format!("must be non-negative, got {v}"),
            ));
        }
    }
    let bands = [
        ("record_offset.conicity_band_m", s.conicity_band_m),
        ("record_offset.offset_bands_m[0]", s.offset_bands_m[0]),
        ("record_offset.offset_bands_m[1]", s.offset_bands_m[1]),
    ];
    for (field, [lo, hi]) in bands {
        if !(lo.is_finite() && hi.is_finite() && lo >= 4.0 * s.grid_m && hi > lo) {
            return Err(RailError::invalid(
                field,
                format!(
                    "needs finite wavelengths min < max, min at least four grid steps ({} m), got [{lo}, {hi}] m",
                    4.0 * s.grid_m
                ),
            ));
        }
    }
    if let Some(c) = s.conicity
        && !(c.is_finite() && c > 0.0)
    {
        return Err(RailError::invalid(
            "record_offset.conicity",
            format!("must be positive, got {c}"),
        ));
    }
    if !(s.min_correlation.is_finite() && (0.0..=1.0).contains(&s.min_correlation)) {
        return Err(RailError::invalid(
            "record_offset.min_correlation",
            format!("must be in [0, 1], got {}", s.min_correlation),
        ));
    }
    Ok(())
}

fn check_rows(rows: &[OffsetSample]) -> Result<()> {
    let field = "measurements";
    if rows.is_empty() {
        return Err(RailError::invalid(field, "no rows"));
    }
    for (k, r) in rows.iter().enumerate() {
        if !(r.distance_m.is_finite()
            && r.speed_mps.is_finite()
            && r.accel_wheelset_mps2.iter().all(|a| a.is_finite())
            && r.accel_bogie_mps2.is_finite()
            && r.gyro_bogie_radps.is_finite())
        {
            return Err(RailError::invalid(
                field,
                format!("row {k}: non-finite distance, speed or sensor value"),
            ));
        }
        if r.speed_mps < 0.0 {
            return Err(RailError::invalid(
                field,
                format!("row {k}: negative speed {} m/s", r.speed_mps),
            ));
        }
        if k > 0 && r.distance_m < rows[k - 1].distance_m {
            return Err(RailError::invalid(
                field,
                format!("row {k}: distance {} m decreases", r.distance_m),
            ));
        }
    }
    Ok(())
}

fn check_record(record: &[RecordedGeometryRow]) -> Result<()> {
    let field = "track_geometry";
    if record.len() < 2 {
        return Err(RailError::invalid(field, "needs at least two points"));
    }
    for (k, r) in record.iter().enumerate() {
        if !(r.distance_m.is_finite() && r.alignment_m.is_finite()) {
            return Err(RailError::invalid(
                field,
                format!("point {k}: non-finite distance or alignment"),
            ));
        }
        if k > 0 && r.distance_m <= record[k - 1].distance_m {
            return Err(RailError::invalid(
                field,
                format!("point {k}: distance {} m does not increase", r.distance_m),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_long_wavelengths_the_model_follows_the_rails() {
        // Far below the kinematic wavelength the wheelsets and the bogie
        // follow the alignment: a_wi/v² → y''(s_b ± l_w), ψ̇_b/v → y''(s_b)
        // (DESIGN.md §3; the lag the module docs measure vanishes).
        let p = VehicleParams::design_default().unwrap();
        let v = 250.0 / 3.6;
        let r = Response::new(&p, v, 0.178, 0.083).unwrap();
        let w = 2.0 * std::f64::consts::PI / 2000.0;
        let h = r.at(v * w);
        let lead = Complex::from_polar(1.0, w * p.l_w_m);
        let trail = Complex::from_polar(1.0, -w * p.l_w_m);
        let follow = -w * w;
        for (c, expected) in [
            (0, lead * follow),
            (1, trail * follow),
            (2, Complex::new(follow, 0.0)),
            (3, Complex::new(follow, 0.0)),
        ] {
            let got = h[c][0] * lead + h[c][1] * trail;
            assert!(
                (got - expected).norm() < 0.02 * expected.norm(),
                "channel {c}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn near_the_bogie_resonance_the_model_amplifies_and_lags() {
        // What makes the direct correlation with y'' fail (module docs):
        // at 20 m wavelength and λ = 0.178 the leading axle box reads
        // several times the rails' y'' with a phase far from zero.
        let p = VehicleParams::design_default().unwrap();
        let v = 250.0 / 3.6;
        let r = Response::new(&p, v, 0.178, 0.0).unwrap();
        let w = 2.0 * std::f64::consts::PI / 20.0;
        let h = r.at(v * w);
        let lead = Complex::from_polar(1.0, w * p.l_w_m);
        let trail = Complex::from_polar(1.0, -w * p.l_w_m);
        let ratio = (h[0][0] * lead + h[0][1] * trail) / (lead * (-w * w));
        assert!(ratio.norm() > 3.0, "{ratio}");
        assert!(ratio.arg().abs() > 0.5, "{ratio}");
    }

    #[test]
    fn the_band_gain_is_one_inside_a_half_at_the_edges_and_zero_outside() {
        let b = Band::new(10.0, 70.0);
        let tau = 2.0 * std::f64::consts::PI;
        assert!((b.gain(tau / 25.0) - 1.0).abs() < 1e-12);
        assert!((b.gain(tau / 10.0) - 0.5).abs() < 1e-12);
        assert!((b.gain(tau / 70.0) - 0.5).abs() < 1e-12);
        assert_eq!(b.gain(tau / 7.0), 0.0);
        assert_eq!(b.gain(tau / 100.0), 0.0);
        assert!((b.max_wavelength_m() - 70.0 * std::f64::consts::SQRT_2).abs() < 1e-9);
        // Noise bandwidth between the edges' distance and the support's.
        let bw = b.bandwidth_rad_per_m();
        assert!(bw > 0.7 * (b.hi - b.lo) && bw < b.hi - b.lo, "{bw}");
    }

    #[test]
    fn a_filtered_sinusoid_keeps_its_phase() {
        // Zero phase: a 30 m sinusoid inside the band comes out unshifted.
        let dx = 0.25;
        let n = 8000;
        let x: Vec<f64> = (0..n)
            .map(|k| (2.0 * std::f64::consts::PI * k as f64 * dx / 30.0).sin())
            .collect();
        let b = Band::new(10.0, 70.0);
        let s = Spectra::new((n + 2000usize).next_power_of_two(), dx);
        let gain = s.filter(&b, |w| b.gain(w).into());
        let y = s.inverse(&s.forward(&x, 200), n, &gain);
        for k in 1000..n - 1000 {
            assert!((y[k] - x[k]).abs() < 0.02, "{k}: {} vs {}", y[k], x[k]);
        }
    }

    #[test]
    fn golden_section_and_interpolation() {
        let (x, f) = golden_max(|x| Ok(-(x - 0.37) * (x - 0.37)), -1.0, 1.0, 1e-6).unwrap();
        assert!((x - 0.37).abs() < 1e-5 && f > -1e-9);
        let parabola = |x: f64| 2.0 - 3.0 * (x - 0.013).powi(2);
        let h = 0.05;
        assert!((vertex(parabola(-h), parabola(0.0), parabola(h), h) - 0.013).abs() < 1e-12);
        assert_eq!(vertex(1.0, 0.0, 1.0, h), 0.0);
        let grid: Vec<f64> = (-8..=8).map(|k| k as f64 * 0.25).collect();
        let (d, j, sigma, _) = peak(|d| 10.0 - 50.0 * (d - 0.61).powi(2), &grid, 0.05);
        assert!((d - 0.61).abs() < 1e-9 && (j - 10.0).abs() < 1e-9);
        assert!((sigma - 0.1).abs() < 1e-9, "{sigma}");
        assert_eq!(next_peak(&[0.0, 1.0, 3.0, 2.0, 2.5, 0.0]), Some(2.5));
        assert_eq!(next_peak(&[0.0, 1.0, 3.0, 2.0, 1.0]), None);
        let line: Vec<f64> = (0..10).map(|k| 2.0 * k as f64 - 3.0).collect();
        assert!((cubic(&line, 4.3) - (2.0 * 4.3 - 3.0)).abs() < 1e-12);
        assert_eq!(argmax(&[1.0, 3.0, 3.0, 2.0]), 1);
    }
}
