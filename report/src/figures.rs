//! The report's figures, in page order, each with the paper figure it corresponds to. One run
//! gives its own figures; several runs are overlaid, one chart per quantity with a legend.

use crate::derived::SwarmSeries;
use crate::markers::fault_markers;
use crate::plot::{Marker, Series, colour};
use crate::run_data::RunData;
use anyhow::Result;

/// A chart of the report: `id` is its anchor in the page, `svg` the inline chart (or `None`
/// with `missing` saying why the run directory cannot give it).
pub struct Figure {
    pub id: &'static str,
    pub title: String,
    pub caption: String,
    pub svg: Option<String>,
    pub missing: Option<String>,
}

impl Figure {
    pub fn new(id: &'static str, title: &str, caption: String, svg: String) -> Figure {
        Figure { id, title: title.to_string(), caption, svg: Some(svg), missing: None }
    }
}

/// Every figure's `id`, in page order (the browser test looks for each).
pub const FIGURE_IDS: [&str; 13] = [
    "paths-top",
    "paths-side",
    "formation-error",
    "distances",
    "yaw",
    "velocity-x",
    "velocity-y",
    "velocity-z",
    "forces",
    "links",
    "delays",
    "energy-peers",
    "energy-time",
];

/// At most this many points per line in the page.
pub const MAX_POINTS: usize = 1600;

/// One run, with what is computed from its traces once for every figure.
pub struct Prepared<'a> {
    pub run: &'a RunData,
    pub swarm: SwarmSeries,
    /// Prefix of its markers' labels in an overlay (`[2] `), empty for one run.
    pub prefix: String,
    /// Its colour in an overlay.
    pub colour: plotters::style::RGBColor,
}

impl<'a> Prepared<'a> {
    pub fn all(runs: &'a [RunData]) -> Result<Vec<Prepared<'a>>> {
        runs.iter()
            .enumerate()
            .map(|(i, run)| {
                let prefix = if runs.len() > 1 { format!("[{}] ", i + 1) } else { String::new() };
                Ok(Prepared { run, swarm: SwarmSeries::of(run)?, prefix, colour: colour(i) })
            })
            .collect()
    }

    /// The run's fault markers.
    pub fn faults(&self) -> Vec<Marker> {
        fault_markers(self.run, &self.prefix)
    }
}

/// Zips a time base with values into a chart's points, thinned for the page.
pub fn points(t: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t.iter().copied().zip(v.iter().copied()).collect();
    crate::plot::thin(&pts, MAX_POINTS)
}

/// A series named and coloured.
pub fn series(
    name: impl Into<String>,
    colour: plotters::style::RGBColor,
    points: Vec<(f64, f64)>,
    thin: bool,
) -> Series {
    Series { name: name.into(), colour, points, thin }
}

/// Every figure of the report, in page order ([`FIGURE_IDS`]).
pub fn all(runs: &[Prepared]) -> Result<Vec<Figure>> {
    let mut figs = crate::paths::figures(runs)?;
    figs.extend(crate::time_figures::figures(runs)?);
    figs.extend(crate::network_figures::figures(runs)?);
    figs.push(crate::time_figures::energy_time(runs)?);
    Ok(figs)
}
