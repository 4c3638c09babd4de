//! The subcommands of `conicity`, and the process-level glue: argument
//! parsing, the one-line error report and the exit status.

mod console;
pub mod convert;
pub mod estimate;
pub mod fleet;
pub mod geometry;
pub mod paper;
pub mod simulate;
pub mod simulate_fleet;
pub mod stability;

use std::ffi::OsString;

use clap::Parser;

use crate::cli::{Cli, Command};
use crate::error::{Result, ToolError};

/// Runs a parsed command line.
///
/// # Errors
/// Whatever the command reports.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Paper(a) => paper::run(&a),
        Command::Geometry(a) => geometry::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::SimulateFleet(a) => simulate_fleet::run(&a),
        Command::Estimate(a) => estimate::run(&a),
        Command::Stability(a) => stability::run(&a),
        Command::Convert(a) => convert::run(&a),
        Command::Fleet(a) => fleet::run(&a),
    }
}

/// Parses `args`, runs the command and returns the exit status: 0 on
/// success, 2 for bad input (with one line on stderr naming the file and the
/// line or field), 1 when a computation fails on valid input.
pub fn main_with_args(args: impl IntoIterator<Item = OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return 0;
            }
            // clap's report is several lines (usage, hint); the contract is
            // one line.
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("conicity: error: {first} (see `conicity --help`)");
            return 2;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            report(&e);
            e.exit_code()
        }
    }
}

/// Prints `e` as one line on stderr.
pub fn report(e: &ToolError) {
    let text = e.to_string().replace('\n', " ");
    eprintln!("conicity: error: {text}");
}

/// Installs a panic hook that prints one line instead of a backtrace and
/// exits with status 101 (a panic is a bug: code paths return errors).
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_owned());
        let place = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "conicity: internal error (a bug, please report it): {}{place}",
            message.replace('\n', " ")
        );
        std::process::exit(101);
    }));
}
