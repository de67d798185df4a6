//! Preemption: SIGTERM (what Slurm and Kubernetes send first) or SIGINT makes a capture take
//! no new frame, finish and write the frames it has submitted, write its manifest and
//! sidecar, and exit with 128 + the signal (143, 130). A second signal ends it at once.

use std::sync::{
    atomic::{AtomicBool, AtomicUsize, Ordering},
    Arc,
};

use anyhow::Context as _;
use signal_hook::consts::{SIGINT, SIGTERM};

/// The signal caught, if any.
pub(super) struct Stop {
    signal: Arc<AtomicUsize>,
}

impl Stop {
    /// Catches SIGTERM and SIGINT from now on (for the rest of the process).
    pub(super) fn catch() -> anyhow::Result<Stop> {
        let signal = Arc::new(AtomicUsize::new(0));
        let caught = Arc::new(AtomicBool::new(false));
        for number in [SIGTERM, SIGINT] {
            // Run in this order: a signal after the first one takes its default action.
            signal_hook::flag::register_conditional_default(number, Arc::clone(&caught))
                .and_then(|_| signal_hook::flag::register(number, Arc::clone(&caught)))
                .and_then(|_| {
                    signal_hook::flag::register_usize(number, Arc::clone(&signal), number as usize)
                })
                .with_context(|| format!("catching signal {number}"))?;
        }
        Ok(Stop { signal })
    }

    /// The signal caught so far: SIGTERM or SIGINT's number.
    pub(super) fn caught(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            number => i32::try_from(number).ok(),
        }
    }
}

/// A signal's name, for the summary line.
pub(super) fn name(signal: i32) -> &'static str {
    match signal {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        _ => "a signal",
    }
}
