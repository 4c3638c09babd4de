//! What the subcommands share for talking to the user: text on stdout
//! ([`emit`]), a progress bar on stderr ([`progress_bar`]) and usage errors
//! ([`usage`]). Its own module so that the subcommands do not import the
//! dispatcher (`commands/mod.rs`) that calls them.

use crate::error::{Result, ToolError};

/// Writes `text` to stdout; a closed pipe (`conicity … | head`) is not an
/// error.
///
/// # Errors
/// [`ToolError::Io`] for other write failures.
pub(crate) fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(ToolError::io("<stdout>", e)),
        _ => Ok(()),
    }
}

/// A progress bar on stderr over `total` items called `unit` (hidden when
/// stderr is not a terminal, so logs and pipes get no control codes); a
/// message set on it shows after the ETA.
pub(crate) fn progress_bar(total: u64, unit: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal as _;
    let target = if std::io::stderr().is_terminal() {
        indicatif::ProgressDrawTarget::stderr()
    } else {
        indicatif::ProgressDrawTarget::hidden()
    };
    let bar = indicatif::ProgressBar::with_draw_target(Some(total), target);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit}, ETA {{eta}} {{msg}}"
    )) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// A usage error for `argument`.
pub(crate) fn usage(argument: &str, message: impl Into<String>) -> ToolError {
    ToolError::Usage {
        argument: argument.to_owned(),
        message: message.into(),
    }
}
