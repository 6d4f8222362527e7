//! Recorded delay traces: a CSV file with header `t_s,delay_s`, times strictly increasing.

use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct DelayTrace {
    pub times_s: Vec<f64>,
    pub delays_s: Vec<f64>,
}

impl DelayTrace {
    pub fn max_delay_s(&self) -> f64 {
        self.delays_s.iter().copied().fold(0.0, f64::max)
    }
}

/// Reads and checks a delay trace; the error says which line is wrong and why.
pub fn load_delay_trace(path: &Path) -> Result<DelayTrace, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read delay trace {}: {e}", path.display()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, header)) if header.split(',').map(str::trim).eq(["t_s", "delay_s"]) => {}
        _ => return Err(format!("{}: the first line must be the header `t_s,delay_s`", path.display())),
    }
    let mut trace = DelayTrace { times_s: Vec::new(), delays_s: Vec::new() };
    for (n, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Option<(f64, f64)> = match fields.as_slice() {
            [t, d] => t.parse().ok().zip(d.parse().ok()),
            _ => None,
        };
        let (t, d) =
            parsed.ok_or_else(|| format!("{} line {}: expected two numbers `t_s,delay_s`", path.display(), n + 1))?;
        if !t.is_finite() || !d.is_finite() || t < 0.0 || d < 0.0 {
            return Err(format!("{} line {}: times and delays must be finite and >= 0", path.display(), n + 1));
        }
        if trace.times_s.last().is_some_and(|&last| t <= last) {
            return Err(format!("{} line {}: times must be strictly increasing", path.display(), n + 1));
        }
        trace.times_s.push(t);
        trace.delays_s.push(d);
    }
    if trace.times_s.is_empty() {
        return Err(format!("{}: the trace has no samples", path.display()));
    }
    Ok(trace)
}
