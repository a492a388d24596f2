//! The top-level guard: how errors and panics leave the program.
//!
//! * An error whose cause is a closed standard output (EPIPE, as in `info … | head -1`) ends
//!   the program quietly with exit code 0: the reader has all it wanted.
//! * Any other error prints `error: …` once (causes whose text the message already holds are
//!   not repeated) and exits with 2.
//! * A panic is caught at the top (`main` wraps the command in `catch_unwind`); the hook only
//!   records its message and location, so panics caught deeper down on purpose (the MCAP
//!   library's, see `store::guard`) print nothing. The top level prints one message asking
//!   for a bug report and exits with 70. A panic from `print!` on a closed stdout is the
//!   EPIPE case above.

use std::io::ErrorKind;
use std::process::ExitCode;
use std::sync::Mutex;

static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Records panics instead of printing them (see the module docs).
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let msg = payload_text(info.payload());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        if let Ok(mut g) = LAST_PANIC.lock() {
            *g = Some(format!("{msg}{at}"));
        }
    }));
}

fn payload_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// True when the error chain holds an EPIPE on a write.
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == ErrorKind::BrokenPipe)
    })
}

/// The error chain as one line, each cause once: a cause whose text the message already
/// contains (thiserror messages often embed their source) is skipped.
pub fn render_chain(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if text.is_empty() || out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// Prints an error (or nothing, for EPIPE) and returns the exit code.
pub fn report_error(err: &anyhow::Error) -> ExitCode {
    if is_broken_pipe(err) {
        return ExitCode::SUCCESS;
    }
    eprintln!("error: {}", render_chain(err));
    ExitCode::from(2)
}

/// Prints a caught panic and returns the exit code (`internal`, or 0/2 for stdout errors).
pub fn report_panic(payload: &(dyn std::any::Any + Send), internal: u8) -> ExitCode {
    let msg = payload_text(payload);
    if msg.contains("failed printing to stdout") {
        if msg.contains("Broken pipe") || msg.contains("os error 32") {
            return ExitCode::SUCCESS;
        }
        eprintln!(
            "error: cannot write to standard output: {}",
            msg.trim_start_matches("failed printing to stdout: ")
        );
        return ExitCode::from(2);
    }
    let detail = LAST_PANIC
        .lock()
        .ok()
        .and_then(|g| g.clone())
        .unwrap_or(msg);
    eprintln!(
        "error: internal error in bridgebounds {}: {detail}\n\
         This is a bug. Please report it with the command line and, if you can, the input \
         files (set RUST_BACKTRACE=1 for a backtrace).",
        env!("CARGO_PKG_VERSION")
    );
    ExitCode::from(internal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_is_not_repeated() {
        let io = std::io::Error::new(
            ErrorKind::NotFound,
            "No such file or directory (os error 2)",
        );
        let e =
            anyhow::Error::new(io).context("x.toml: read: No such file or directory (os error 2)");
        let s = render_chain(&e);
        assert_eq!(s.matches("os error 2").count(), 1, "{s}");
    }

    #[test]
    fn epipe_is_quiet() {
        let e = anyhow::Error::new(std::io::Error::from(ErrorKind::BrokenPipe)).context("write");
        assert!(is_broken_pipe(&e));
    }
}
