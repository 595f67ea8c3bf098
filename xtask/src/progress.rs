//! Signs of life for the long tasks: every line goes through [`say`], a stage ([`Stage`])
//! names what runs, and a ticker thread ([`start_ticker`]) repeats the running stage with its
//! elapsed time, what it reported last and an estimate of the time left whenever nothing was
//! printed for [`QUIET_SECONDS`], so that no stretch of the log is silent for longer.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Longest stretch without a line on stderr while a stage runs.
pub(crate) const QUIET_SECONDS: u64 = 15;

struct State {
    stage: Option<(String, Instant)>,
    /// Share of the stage done, if it knows, and what it is doing.
    fraction: Option<f64>,
    detail: String,
    last_line: Option<Instant>,
}

static STATE: Mutex<State> = Mutex::new(State {
    stage: None,
    fraction: None,
    detail: String::new(),
    last_line: None,
});

fn state() -> std::sync::MutexGuard<'static, State> {
    STATE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Prints `line` on stderr (prefixed `xtask: `) and notes the time.
pub(crate) fn say(line: impl AsRef<str>) {
    let mut state = state();
    eprintln!("xtask: {}", line.as_ref());
    state.last_line = Some(Instant::now());
}

/// `12 s`, `3 min 05 s`.
pub(crate) fn duration(seconds: f64) -> String {
    let seconds = seconds.max(0.0).round() as u64;
    if seconds < 60 {
        format!("{seconds} s")
    } else {
        format!("{} min {:02} s", seconds / 60, seconds % 60)
    }
}

/// The time left of a stage `elapsed` seconds in with `fraction` of it done.
fn time_left(elapsed: f64, fraction: Option<f64>) -> String {
    match fraction {
        Some(f) if f > 0.02 && f < 1.0 => {
            format!("about {} left", duration(elapsed * (1.0 - f) / f))
        }
        _ => "time left unknown".to_string(),
    }
}

/// The running stage's status line.
fn status(state: &State) -> Option<String> {
    let (name, started) = state.stage.as_ref()?;
    let elapsed = started.elapsed().as_secs_f64();
    let detail = if state.detail.is_empty() {
        String::new()
    } else {
        format!(", {}", state.detail)
    };
    Some(format!(
        "  {name}: {}{detail}; {}",
        duration(elapsed),
        time_left(elapsed, state.fraction)
    ))
}

/// Starts the thread that prints the running stage's status when stderr was quiet for
/// [`QUIET_SECONDS`]. It runs until the process ends.
pub(crate) fn start_ticker() {
    std::thread::spawn(|| {
        loop {
            std::thread::sleep(Duration::from_secs(1));
            let mut state = state();
            let quiet = state
                .last_line
                .is_none_or(|t| t.elapsed() >= Duration::from_secs(QUIET_SECONDS));
            if quiet && let Some(line) = status(&state) {
                eprintln!("xtask: {line}");
                state.last_line = Some(Instant::now());
            }
        }
    });
}

/// A running stage: announced when made, its time printed when dropped.
pub(crate) struct Stage {
    name: String,
    started: Instant,
}

impl Stage {
    /// Announces `name` (`"writing: ProbS fit"`) and makes it the running stage.
    pub(crate) fn new(name: impl Into<String>) -> Self {
        let name = name.into();
        say(format!("  {name} ..."));
        let started = Instant::now();
        let mut state = state();
        state.stage = Some((name.clone(), started));
        state.fraction = None;
        state.detail.clear();
        Self { name, started }
    }

    /// What the stage is doing now and, if it knows, the share of it done (in `[0, 1]`).
    pub(crate) fn report(&self, fraction: Option<f64>, detail: impl Into<String>) {
        let mut state = state();
        state.fraction = fraction;
        state.detail = detail.into();
    }

    /// Seconds since the stage began.
    pub(crate) fn seconds(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

impl Drop for Stage {
    fn drop(&mut self) {
        {
            let mut state = state();
            state.stage = None;
            state.fraction = None;
            state.detail.clear();
        }
        say(format!("  {}: {:.1} s", self.name, self.seconds()));
    }
}

/// A progress callback for [`probs::Params::fit_with_progress`] that reports the run (start,
/// restart, search), iteration, library size and objective to `stage`.
pub(crate) fn fit_reporter<'a>(
    stage: &'a Stage,
    params: &probs::Params,
) -> impl FnMut(&probs::Iteration) + Send + 'a {
    let mut run = probs::progress::FitProgress::new(params, false);
    let max_iterations = params.em.max_iterations;
    move |record: &probs::Iteration| {
        run.update(record);
        stage.report(
            Some(run.fraction(record.iteration, max_iterations)),
            format!(
                "{}, iteration {}, {} primitives, log p {:.4e}",
                run.describe(),
                record.iteration,
                record.primitives,
                record.log_likelihood
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_estimates_read_as_words() {
        assert_eq!(duration(12.4), "12 s");
        assert_eq!(duration(185.0), "3 min 05 s");
        // A quarter done after 10 s: 30 s to go.
        assert_eq!(time_left(10.0, Some(0.25)), "about 30 s left");
        assert_eq!(time_left(10.0, None), "time left unknown");
        assert_eq!(time_left(10.0, Some(1.0)), "time left unknown");
    }
}
