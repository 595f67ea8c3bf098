//! Which part of a fit is running, from the records that
//! [`Params::fit_with_progress`](crate::Params::fit_with_progress) reports: the start (of
//! [`Start::Best`]'s three, or the single one), a restart round, or the semi-Markov model's
//! search over library sizes. For progress displays (the `probs` tool's bar, `cargo xtask`).

use crate::params::{Params, Start};
use crate::results::{Event, Iteration};

/// What a fit is doing, updated record by record with [`FitProgress::update`].
#[derive(Debug, Clone)]
pub struct FitProgress {
    starts: Vec<&'static str>,
    restarts: usize,
    run: usize,
    last_iteration: Option<usize>,
    searching: bool,
}

/// The name of a start as the command line spells it.
fn start_name(start: Start) -> &'static str {
    match start {
        Start::AllCuts => "all-cuts",
        Start::AllSegments => "all-segments",
        Start::RandomSegmentation => "random-segmentation",
        Start::Annealed => "annealed",
        Start::Best => "best",
        Start::Given => "given",
    }
}

impl FitProgress {
    /// For a fit with `params`; `given` when it starts from a given segmentation
    /// ([`Params::fit_from`](crate::Params::fit_from)).
    pub fn new(params: &Params, given: bool) -> Self {
        let iterations = params.em.max_iterations > 0;
        let starts = match params.search.start {
            _ if given => vec![Start::Given],
            Start::Best if iterations => vec![
                Start::AllCuts,
                Start::AllSegments,
                Start::RandomSegmentation,
            ],
            Start::Best | Start::Annealed if !iterations => vec![Start::AllCuts],
            other => vec![other],
        };
        Self {
            starts: starts.into_iter().map(start_name).collect(),
            restarts: if given || !iterations {
                0
            } else {
                params.search.restarts
            },
            run: 0,
            last_iteration: None,
            searching: false,
        }
    }

    /// Takes the next record: a record whose iteration does not follow the previous one begins
    /// a new run (the next start, then the restarts, then the library search); a record with
    /// an [`Event::LibraryMove`] belongs to the library search. Tempered records (annealing)
    /// leave the run unchanged.
    pub fn update(&mut self, record: &Iteration) {
        if record.tempered.is_some() {
            return;
        }
        if record
            .events
            .iter()
            .any(|e| matches!(e, Event::LibraryMove { .. }))
        {
            self.searching = true;
        }
        if let Some(last) = self.last_iteration
            && record.iteration <= last
        {
            self.run += 1;
        }
        if self.run >= self.starts.len() + self.restarts {
            self.searching = true;
        }
        self.last_iteration = Some(record.iteration);
    }

    /// Runs before the library search: the starts and the restarts.
    pub fn runs(&self) -> usize {
        self.starts.len() + self.restarts
    }

    /// `"start all-segments (2 of 3)"`, `"restart 1 of 4"` or `"library search"`.
    pub fn describe(&self) -> String {
        if self.searching {
            "library search".to_string()
        } else if self.run < self.starts.len() {
            let name = self.starts[self.run];
            if self.starts.len() > 1 {
                format!("start {name} ({} of {})", self.run + 1, self.starts.len())
            } else {
                format!("start {name}")
            }
        } else {
            format!(
                "restart {} of {}",
                self.run + 1 - self.starts.len(),
                self.restarts
            )
        }
    }

    /// The share of the runs before the library search that is done, counting a run at
    /// `iteration` of at most `max_iterations` as that fraction of one, in `[0, 1]`.
    pub fn fraction(&self, iteration: usize, max_iterations: usize) -> f64 {
        if self.searching {
            return 1.0;
        }
        let within = iteration as f64 / max_iterations.max(1) as f64;
        ((self.run as f64 + within.min(1.0)) / self.runs().max(1) as f64).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(iteration: usize, events: Vec<Event>) -> Iteration {
        Iteration {
            iteration,
            log_likelihood: 0.0,
            primitives: 2,
            active_cuts: vec![1],
            seconds: 0.0,
            note: None,
            events,
            tempered: None,
        }
    }

    #[test]
    fn the_runs_of_the_best_start_are_named_in_turn() {
        let mut progress = FitProgress::new(&Params::default().restarts(1), false);
        let mut names = Vec::new();
        // all-cuts: baseline 0, then 1..=3; all-segments 1..=2; random 1..=4; restart 1..=5;
        // the search continues the best run's history at 4.
        for iteration in [0, 1, 2, 3, 1, 2, 1, 2, 3, 4, 1, 2, 3, 4, 5, 4] {
            progress.update(&record(iteration, Vec::new()));
            names.push(progress.describe());
        }
        assert_eq!(names[0], "start all-cuts (1 of 3)");
        assert_eq!(names[3], "start all-cuts (1 of 3)");
        assert_eq!(names[4], "start all-segments (2 of 3)");
        assert_eq!(names[6], "start random-segmentation (3 of 3)");
        assert_eq!(names[10], "restart 1 of 1");
        assert_eq!(names[14], "restart 1 of 1");
        assert_eq!(names[15], "library search");
        assert!((progress.fraction(2, 30) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_single_start_and_a_library_move() {
        let params = Params::default().start(Start::AllCuts);
        let mut progress = FitProgress::new(&params, false);
        progress.update(&record(0, Vec::new()));
        assert_eq!(progress.describe(), "start all-cuts");
        assert!((progress.fraction(15, 30) - 0.5).abs() < 1e-12);
        progress.update(&record(
            1,
            vec![Event::LibraryMove {
                action: crate::results::LibraryMove::Remove(0),
                from: 2,
                to: 1,
                gain: 1.0,
            }],
        ));
        assert_eq!(progress.describe(), "library search");
        let given = FitProgress::new(&Params::default(), true);
        assert_eq!(given.describe(), "start given");
    }
}
