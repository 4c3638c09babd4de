//! The estimator model discretised as configured: explicit Euler (the
//! paper's Eqs. 15–16) or RK4, both with exact Jacobians of the discrete map.
//! The measurement is the continuous model's, passed through.

use faer::MatMut;
use kalman::discretize::{
    ContinuousJacobian, ContinuousParamJacobian, ContinuousProcess, Euler, Rk4,
};
use kalman::{
    Dims, Measurement, MeasurementJacobian, MeasurementParamJacobian, Process, ProcessJacobian,
    ProcessParamJacobian, Result as KResult,
};

use super::estimator_config::Discretisation;
use super::model::ConicityModel;

/// A continuous estimator model ([`ConicityModel`] by default, or the
/// profile model) with the configured discretisation.
#[derive(Debug, Clone)]
pub enum DiscreteModel<M: ContinuousProcess<f64> = ConicityModel> {
    /// Explicit Euler.
    Euler(Euler<f64, M>),
    /// Classical RK4 (boxed: its stage buffers make it the larger variant).
    Rk4(Box<Rk4<f64, M>>),
}

impl<M: ContinuousProcess<f64>> DiscreteModel<M> {
    /// Discretises `model`.
    pub fn new(model: M, how: Discretisation) -> Self {
        match how {
            Discretisation::Euler => Self::Euler(Euler::new(model)),
            Discretisation::Rk4 => Self::Rk4(Box::new(Rk4::new(model))),
        }
    }

    /// How the model is discretised.
    pub fn discretisation(&self) -> Discretisation {
        match self {
            Self::Euler(_) => Discretisation::Euler,
            Self::Rk4(_) => Discretisation::Rk4,
        }
    }

    /// The continuous model.
    pub fn continuous(&self) -> &M {
        match self {
            Self::Euler(m) => m.inner(),
            Self::Rk4(m) => m.inner(),
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            DiscreteModel::Euler($m) => $e,
            DiscreteModel::Rk4($m) => $e,
        }
    };
}

impl<M: ContinuousProcess<f64>> Process<f64> for DiscreteModel<M> {
    fn dims(&self) -> Dims {
        dispatch!(self, m => m.dims())
    }
    fn predict(&self, x: &[f64], th: &[f64], u: &[f64], dt: f64, out: &mut [f64]) -> KResult<()> {
        dispatch!(self, m => m.predict(x, th, u, dt, out))
    }
}

impl<M: ContinuousJacobian<f64>> ProcessJacobian<f64> for DiscreteModel<M> {
    fn df_dx(&self, x: &[f64], th: &[f64], u: &[f64], dt: f64, f: MatMut<'_, f64>) -> KResult<()> {
        dispatch!(self, m => m.df_dx(x, th, u, dt, f))
    }
}

impl<M: ContinuousJacobian<f64> + ContinuousParamJacobian<f64>> ProcessParamJacobian<f64>
    for DiscreteModel<M>
{
    fn df_dtheta(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        dt: f64,
        f: MatMut<'_, f64>,
    ) -> KResult<()> {
        dispatch!(self, m => m.df_dtheta(x, th, u, dt, f))
    }

    // Forwarded, not left to the trait's default (the three methods in
    // turn): the wrappers evaluate their stages once for all three, which
    // is what the fixed-size filters call. The RK4 wrapper is called
    // through the box (`**m`): `Box`'s forwarding impl of the trait cannot
    // forward this method (it needs `Sized`), so `m.…` would get the default.
    fn predict_with_jacobians(
        &self,
        x: &[f64],
        th: &[f64],
        u: &[f64],
        dt: f64,
        out: &mut [f64],
        f: MatMut<'_, f64>,
        g: MatMut<'_, f64>,
    ) -> KResult<()> {
        match self {
            Self::Euler(m) => m.predict_with_jacobians(x, th, u, dt, out, f, g),
            Self::Rk4(m) => (**m).predict_with_jacobians(x, th, u, dt, out, f, g),
        }
    }
}

impl<M: ContinuousProcess<f64> + Measurement<f64>> Measurement<f64> for DiscreteModel<M> {
    fn measurement_dim(&self) -> usize {
        dispatch!(self, m => m.measurement_dim())
    }
    fn measure(&self, x: &[f64], th: &[f64], y: &mut [f64]) -> KResult<()> {
        dispatch!(self, m => m.measure(x, th, y))
    }
}

impl<M: ContinuousProcess<f64> + MeasurementJacobian<f64>> MeasurementJacobian<f64>
    for DiscreteModel<M>
{
    fn dh_dx(&self, x: &[f64], th: &[f64], h: MatMut<'_, f64>) -> KResult<()> {
        dispatch!(self, m => m.dh_dx(x, th, h))
    }
}

impl<M: ContinuousProcess<f64> + MeasurementParamJacobian<f64>> MeasurementParamJacobian<f64>
    for DiscreteModel<M>
{
    fn dh_dtheta(&self, x: &[f64], th: &[f64], h: MatMut<'_, f64>) -> KResult<()> {
        dispatch!(self, m => m.dh_dtheta(x, th, h))
    }
}
