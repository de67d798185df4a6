//! `RELIEF_LOG=timings`: one line on stderr per start-up stage (what it took, and the time
//! since `main` began), to see where the time to the first PNG goes.

use std::{sync::OnceLock, time::Instant};

struct Clock {
    start: Instant,
    last: std::sync::Mutex<Instant>,
}

static CLOCK: OnceLock<Option<Clock>> = OnceLock::new();

/// Starts the clock (at the top of `main`); marks are printed only with `RELIEF_LOG=timings`.
pub(crate) fn start() {
    CLOCK.get_or_init(|| {
        let on = std::env::var("RELIEF_LOG").is_ok_and(|v| v.split(',').any(|s| s == "timings"));
        on.then(|| Clock {
            start: Instant::now(),
            last: std::sync::Mutex::new(Instant::now()),
        })
    });
}

/// Prints how long the stage that just ended took.
pub(crate) fn mark(stage: &str) {
    let Some(Some(clock)) = CLOCK.get() else {
        return;
    };
    let now = Instant::now();
    let Ok(mut last) = clock.last.lock() else {
        return;
    };
    eprintln!(
        "relief: timing: {stage}: {:.1} ms (at {:.1} ms)",
        (now - *last).as_secs_f64() * 1e3,
        (now - clock.start).as_secs_f64() * 1e3
    );
    *last = now;
}

/// Prints a line of what a stage did (the path a frame took), under `RELIEF_LOG=timings`.
pub(crate) fn note(line: &str) {
    if let Some(Some(_)) = CLOCK.get() {
        eprintln!("relief: timing: {line}");
    }
}
