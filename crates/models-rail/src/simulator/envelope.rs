//! The instantaneous lateral amplitude of a wheelset: the running maximum of
//! |y_w − y_irr| over the last `window` samples, or, with a speed profile,
//! over the samples of the last `window` metres of travel.
//!
//! Why a running maximum: the equivalent conicity is defined for a harmonic
//! oscillation of amplitude ŷ (EN 15302), and the peak of |y| over about one
//! period is the amplitude of such an oscillation; in a steady curve it is
//! the quasi-static offset, which is what the wheelset's rolling-radius
//! difference then depends on. The window is given as a length of track
//! (default 20 m, about one kinematic bogie wavelength at conicity 0.18, so
//! 0.29 s at 250 km/h): the kinematic wavelength is a length, so when the
//! speed changes the window follows the distance, not the time. At constant
//! speed it is the nearest whole number of samples to that length (as
//! before speed profiles existed); with a profile, the samples whose bogie
//! distance lies less than the window behind the present one.
//!
//! Limits: it lags a growing oscillation by up to a window; for an offset
//! plus an oscillation it gives offset + amplitude, while the conicity
//! function is defined for zero-mean motion; for broadband (random) motion
//! it is an extreme value and exceeds the RMS by a factor of about 2–3.

use std::collections::VecDeque;

/// Running maximum of a stream over a window of a position key (monotonic
/// deque, O(1) amortised per sample): a sample count ([`RunningMax::new`],
/// [`RunningMax::push`]) or a distance ([`RunningMax::over_distance`],
/// [`RunningMax::push_at`]).
#[derive(Debug, Clone)]
pub(crate) struct RunningMax {
    /// Width of the window in key units; an entry with key j is dropped
    /// once j + window <= the present key.
    window: f64,
    k: usize,
    deque: VecDeque<(f64, f64)>,
}

impl RunningMax {
    /// Over the last `window` samples (at least one).
    pub fn new(window: usize) -> Self {
        let window = window.max(1);
        RunningMax {
            window: window as f64,
            k: 0,
            deque: VecDeque::with_capacity(window + 1),
        }
    }

    /// Over the samples less than `window_m` (positive) behind the present
    /// position ([`RunningMax::push_at`]).
    pub fn over_distance(window_m: f64) -> Self {
        RunningMax {
            window: window_m,
            k: 0,
            deque: VecDeque::new(),
        }
    }

    /// Adds a value and returns the maximum over the last `window` values.
    pub fn push(&mut self, value: f64) -> f64 {
        // Sample indices are exact in f64 up to 2^53.
        let key = self.k as f64;
        self.push_at(key, value)
    }

    /// Adds a value at position `key` (non-decreasing from call to call) and
    /// returns the maximum over the entries with key j + window > `key`
    /// (the present one included, the window being positive).
    pub fn push_at(&mut self, key: f64, value: f64) -> f64 {
        while let Some(&(_, back)) = self.deque.back() {
            if back <= value {
                self.deque.pop_back();
            } else {
                break;
            }
        }
        self.deque.push_back((key, value));
        while let Some(&(j, _)) = self.deque.front() {
            if j + self.window <= key {
                self.deque.pop_front();
            } else {
                break;
            }
        }
        self.k += 1;
        self.deque.front().map_or(value, |&(_, v)| v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_brute_force_maximum() {
        let xs: Vec<f64> = (0..500)
            .map(|i| ((i as f64) * 0.37).sin().abs() * (1.0 + i as f64 / 100.0))
            .collect();
        for w in [1usize, 3, 17, 100] {
            let mut r = RunningMax::new(w);
            for (k, &x) in xs.iter().enumerate() {
                let got = r.push(x);
                let lo = (k + 1).saturating_sub(w);
                let want = xs[lo..=k].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(got, want, "w = {w}, k = {k}");
            }
        }
    }

    #[test]
    fn over_distance_keeps_what_lies_within_the_window() {
        // Uneven spacing, as at a changing speed.
        let keys: Vec<f64> = (0..400).map(|i| 0.01 * (i as f64).powf(1.5)).collect();
        let xs: Vec<f64> = (0..400).map(|i| ((i as f64) * 0.61).cos().abs()).collect();
        for w in [0.05, 1.0, 7.3] {
            let mut r = RunningMax::over_distance(w);
            for k in 0..keys.len() {
                let got = r.push_at(keys[k], xs[k]);
                let want = (0..=k)
                    .filter(|&j| keys[j] + w > keys[k])
                    .map(|j| xs[j])
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(got, want, "w = {w}, k = {k}");
            }
        }
    }
}
