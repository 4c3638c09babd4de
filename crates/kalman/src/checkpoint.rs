//! Serialisable filter state, for checkpoints that resume bit for bit.
//!
//! faer 0.24 matrices have no serde support, so checkpoints hold plain
//! column-major vectors ([`MatrixData`]).
//!
//! Bit-for-bit resumption needs a format that round-trips floats exactly:
//! bincode-like binary formats do; with `serde_json` enable its
//! `float_roundtrip` feature (its default parser may be off by one ulp).

use faer::{MatMut, MatRef};
use serde::{Deserialize, Serialize};

use crate::diagnostics::NisMonitor;
use crate::{KalmanError, Result, Scalar};

/// A dense matrix as plain data: `nrows`, `ncols` and the entries in
/// column-major order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct MatrixData<T> {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Entries, column after column.
    pub data: Vec<T>,
}

impl<T: Scalar> MatrixData<T> {
    /// Copies a faer matrix.
    pub fn from_mat(m: MatRef<'_, T>) -> Self {
        let mut data = Vec::with_capacity(m.nrows() * m.ncols());
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                data.push(m[(i, j)]);
            }
        }
        Self {
            nrows: m.nrows(),
            ncols: m.ncols(),
            data,
        }
    }

    /// Writes the entries into the view `dst`, checking the shape against it.
    pub(crate) fn write_view(&self, what: &'static str, mut dst: MatMut<'_, T>) -> Result<()> {
        crate::error::check_dim(what, dst.nrows(), self.nrows)?;
        crate::error::check_dim(what, dst.ncols(), self.ncols)?;
        crate::error::check_dim(what, self.nrows * self.ncols, self.data.len())?;
        crate::error::check_finite(what, &self.data)?;
        for j in 0..self.ncols {
            for i in 0..self.nrows {
                dst[(i, j)] = self.data[j * self.nrows + i];
            }
        }
        Ok(())
    }
}

/// Copies a checkpointed vector into `dst`, checking length and finiteness.
pub(crate) fn write_vec<T: Scalar>(what: &'static str, dst: &mut [T], src: &[T]) -> Result<()> {
    crate::error::check_dim(what, dst.len(), src.len())?;
    crate::error::check_finite(what, src)?;
    dst.copy_from_slice(src);
    Ok(())
}

/// Restores an optional NIS monitor, which must match the filter's
/// configuration.
pub(crate) fn restore_monitor(
    dst: &mut Option<NisMonitor>,
    src: &Option<NisMonitor>,
) -> Result<()> {
    match (dst.as_ref(), src) {
        (None, None) => Ok(()),
        (Some(a), Some(b)) if a.config() == b.config() => {
            b.check_consistent()?;
            *dst = Some(b.clone());
            Ok(())
        }
        _ => Err(KalmanError::InvalidConfig {
            field: "checkpoint.nis_window",
            message: "the checkpoint's NIS window does not match the filter's".into(),
        }),
    }
}

/// The complete state of an [`Ekf`](crate::Ekf) between steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct EkfCheckpoint<T> {
    /// Completed steps.
    pub step: u64,
    /// State estimate.
    pub x: Vec<T>,
    /// State covariance.
    pub p: MatrixData<T>,
    /// Fixed parameters passed to the model.
    pub theta: Vec<T>,
    /// Process noise (adapted, if adaptation is on).
    pub q: MatrixData<T>,
    /// Measurement noise (adapted, if adaptation is on).
    pub r: MatrixData<T>,
    /// The windowed NIS test.
    pub nis_window: Option<NisMonitor>,
}

/// The complete state of a [`DualEkf`](crate::DualEkf) between steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
pub struct DualEkfCheckpoint<T> {
    /// Completed steps.
    pub step: u64,
    /// State estimate.
    pub x: Vec<T>,
    /// State covariance.
    pub p_x: MatrixData<T>,
    /// Parameter estimate.
    pub theta: Vec<T>,
    /// Parameter covariance.
    pub p_theta: MatrixData<T>,
    /// State process noise.
    pub q_x: MatrixData<T>,
    /// Parameter process noise.
    pub q_theta: MatrixData<T>,
    /// State filter measurement noise.
    pub r_x: MatrixData<T>,
    /// Parameter filter measurement noise.
    pub r_theta: MatrixData<T>,
    /// The recurrent derivative ∂x/∂θ (n × p; zero for the static variant).
    pub dx_dtheta: MatrixData<T>,
    /// The windowed NIS test.
    pub nis_window: Option<NisMonitor>,
}
