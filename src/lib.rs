//! The `conicity` command-line tool.

pub mod cli;
pub mod commands;
pub mod config;
pub mod contact_setup;
pub mod error;
pub mod estimation;
pub mod fleet;
pub mod fleet_spec;
pub mod geometry_report;
pub mod hollow_wear;
pub mod io;
pub mod paper_report;
pub mod plot;
pub mod service_report;
