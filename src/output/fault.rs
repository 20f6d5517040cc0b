//! What can stop a commit half-way, made testable: SIGINT and SIGTERM while the set is
//! being renamed in (caught, so that the commit can finish or roll back), and the test
//! hook `MRRCAL_FAULT`, which makes the K-th rename of the process fail, abort the
//! process, or raise SIGTERM. Without `MRRCAL_FAULT` the hook does nothing.

use crate::error::CliError;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::io;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The environment variable of the fault-injection hook.
pub const FAULT_VAR: &str = "MRRCAL_FAULT";

/// A fault to inject at the K-th rename (1-based) of a destination into place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// `rename:K`: the rename fails with an I/O error.
    Fail(usize),
    /// `abort:K`: the process aborts (SIGABRT) instead of renaming.
    Abort(usize),
    /// `term:K`: the process sends itself SIGTERM, then renames.
    Term(usize),
}

impl Fault {
    /// Parse `rename:K`, `abort:K` or `term:K` (K ≥ 1).
    pub fn parse(text: &str) -> Option<Fault> {
        let (what, k) = text.split_once(':')?;
        let k: usize = k.parse().ok().filter(|k| *k >= 1)?;
        match what {
            "rename" => Some(Fault::Fail(k)),
            "abort" => Some(Fault::Abort(k)),
            "term" => Some(Fault::Term(k)),
            _ => None,
        }
    }
}

/// The fault `MRRCAL_FAULT` asks for, if any; a value that is not one of the forms
/// is an error (a mistyped test hook must not pass silently).
pub fn configured() -> Result<Option<Fault>, CliError> {
    match std::env::var(FAULT_VAR) {
        Err(_) => Ok(None),
        Ok(text) => Fault::parse(&text).map(Some).ok_or_else(|| {
            CliError::Usage(format!(
                "{FAULT_VAR}: '{}' is not rename:K, abort:K or term:K (K >= 1)",
                crate::output::names::escape_controls(&text)
            ))
        }),
    }
}

static RENAMES: AtomicUsize = AtomicUsize::new(0);

/// Called before each rename of a destination into place: counts it and injects the
/// configured fault when the count reaches K.
pub fn before_rename(fault: Option<Fault>) -> io::Result<()> {
    let n = RENAMES.fetch_add(1, Ordering::SeqCst) + 1;
    match fault {
        Some(Fault::Fail(k)) if k == n => Err(io::Error::other(format!("{FAULT_VAR}=rename:{k}"))),
        Some(Fault::Abort(k)) if k == n => std::process::abort(),
        Some(Fault::Term(k)) if k == n => signal_hook::low_level::raise(SIGTERM),
        _ => Ok(()),
    }
}

/// SIGINT and SIGTERM as seen by the commit: outside a commit they keep their default
/// action (the process ends); inside, they are recorded and the commit decides.
struct Handlers {
    outside: Arc<AtomicBool>,
    received: Arc<AtomicUsize>,
}

fn handlers() -> Result<&'static Handlers, CliError> {
    static HANDLERS: OnceLock<Result<Handlers, String>> = OnceLock::new();
    HANDLERS
        .get_or_init(|| {
            let h = Handlers {
                outside: Arc::new(AtomicBool::new(true)),
                received: Arc::new(AtomicUsize::new(0)),
            };
            for signal in [SIGINT, SIGTERM] {
                // The default action first: it ends the process when outside a commit.
                signal_hook::flag::register_conditional_default(signal, Arc::clone(&h.outside))
                    .and_then(|_| {
                        signal_hook::flag::register_usize(signal, Arc::clone(&h.received), signal as usize)
                    })
                    .map_err(|e| format!("cannot handle signal {signal}: {e}"))?;
            }
            Ok(h)
        })
        .as_ref()
        .map_err(|e| CliError::Output(e.clone()))
}

/// The window of a commit during which SIGINT and SIGTERM are caught; dropping it
/// gives them back their default action.
pub struct Window(&'static Handlers);

impl Window {
    /// Start catching SIGINT and SIGTERM.
    pub fn open() -> Result<Window, CliError> {
        let h = handlers()?;
        h.received.store(0, Ordering::SeqCst);
        h.outside.store(false, Ordering::SeqCst);
        Ok(Window(h))
    }

    /// The signal caught so far in this window, if any.
    pub fn caught(&self) -> Option<i32> {
        match self.0.received.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

impl Drop for Window {
    fn drop(&mut self) {
        self.0.outside.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::Fault;

    #[test]
    fn fault_forms() {
        assert_eq!(Fault::parse("rename:2"), Some(Fault::Fail(2)));
        assert_eq!(Fault::parse("abort:1"), Some(Fault::Abort(1)));
        assert_eq!(Fault::parse("term:3"), Some(Fault::Term(3)));
        for bad in ["rename:0", "rename", "abort:x", "kill:1", ""] {
            assert_eq!(Fault::parse(bad), None, "{bad}");
        }
    }
}
