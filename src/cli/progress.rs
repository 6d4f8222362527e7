//! The one progress bar of the commands that take a while (run, compare, sweep), on stderr.
//! indicatif draws nothing when stderr is not a terminal, so scripts and tests see no bar.

use indicatif::{ProgressBar, ProgressStyle};
use std::borrow::Cow;

/// Whether the bar shows an estimate of the time left.
pub enum Eta {
    Shown,
    /// No estimate: compare's bar has never shown one.
    Hidden,
}

/// A bar over `parts` parts of work (a run, a topology, a sweep's runs).
pub struct Bar(ProgressBar);

impl Bar {
    pub fn new(parts: u64, eta: Eta) -> Bar {
        let template = match eta {
            Eta::Shown => "{bar:40} {percent:>3}% {msg} elapsed {elapsed_precise} eta {eta}",
            Eta::Hidden => "{bar:40} {percent:>3}% {msg} elapsed {elapsed_precise}",
        };
        // Each part in thousandths: fine enough for 40 cells and a percentage.
        let bar = ProgressBar::new(parts * 1000);
        bar.set_style(ProgressStyle::with_template(template).expect("static template"));
        // Redrawn (the elapsed time) even while the work reports nothing, e.g. a large swarm's
        // peers being built: the command shows it is alive within a second.
        bar.enable_steady_tick(std::time::Duration::from_millis(250));
        Bar(bar)
    }

    /// Prints a line on stderr above the bar.
    pub fn println(&self, line: impl AsRef<str>) {
        self.0.suspend(|| eprintln!("{}", line.as_ref()));
    }

    /// `done` parts are done (a fraction of one counts), and `msg` says where the work is.
    pub fn show(&self, done: f64, msg: impl Into<Cow<'static, str>>) {
        self.0.set_position((done * 1000.0) as u64);
        self.0.set_message(msg);
    }

    /// Takes the bar off the terminal, before the command prints its result.
    pub fn clear(self) {
        self.0.finish_and_clear();
    }
}
