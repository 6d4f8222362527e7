//! The page: one self-contained HTML file (inline CSS and SVG, no script, font or URL from
//! outside), the table of summary.json's figures first, then every figure with its caption.

use crate::figures::Figure;
use crate::run_data::RunData;
use serde_json::Value;
use std::fmt::Write;

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The summary's keys shown first, in the order of docs/summary.md; every other scalar follows
/// in name order, so figures added to summary.json later appear too.
const FIRST: [&str; 20] = [
    "scenario",
    "seed",
    "transport",
    "clock",
    "field",
    "variant",
    "law",
    "sim_time_s",
    "wall_time_s",
    "formation_rms_error_m",
    "formation_gathered_at_s",
    "flight_formation_rms_error_m",
    "flight_formation_peak_error_m",
    "min_inter_uav_distance_m",
    "min_obstacle_clearance_m",
    "leader_velocity_tracking_corr",
    "max_feedback_force_n",
    "passed_obstacles",
    "all_passed_at_s",
    "trace_sha256",
];

/// The rows of the table: (key, value per run); `null` shows as n/a with the run's reason.
fn rows(runs: &[RunData]) -> Vec<(String, Vec<String>)> {
    let mut keys: Vec<String> = FIRST.iter().map(|k| k.to_string()).collect();
    let mut rest = std::collections::BTreeSet::new();
    for r in runs {
        if let Some(obj) = r.summary.as_object() {
            rest.extend(
                obj.iter()
                    .filter(|(k, v)| !v.is_object() && !v.is_array() && !FIRST.contains(&k.as_str()))
                    .map(|(k, _)| k.clone()),
            );
        }
    }
    keys.extend(rest);
    let mut out: Vec<(String, Vec<String>)> =
        keys.into_iter().map(|k| (k.clone(), runs.iter().map(|r| cell(&r.summary, &[k.as_str()])).collect())).collect();
    for path in [
        ["energy", "total_j"],
        ["energy", "tx_j"],
        ["energy", "rx_j"],
        ["uav_links_in_use", "mean"],
        ["uav_links_in_use", "max"],
        ["uav_links_in_use", "at_end"],
    ] {
        out.push((path.join("."), runs.iter().map(|r| cell(&r.summary, &path)).collect()));
    }
    out.retain(|(_, v)| v.iter().any(|c| c != "-"));
    out
}

/// One value of the summary, by path, as text ("-" when absent).
fn cell(summary: &Value, path: &[&str]) -> String {
    let v = path.iter().try_fold(summary, |v, k| v.get(*k));
    match v {
        None => "-".into(),
        Some(Value::Null) => {
            let why = summary.get("reasons").and_then(|r| r.get(path[0])).and_then(Value::as_str);
            why.map_or("n/a".into(), |w| format!("n/a ({w})"))
        }
        Some(Value::String(s)) => s.clone(),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(f) if n.is_f64() => format!("{f:.6}").trim_end_matches('0').trim_end_matches('.').to_string(),
            _ => n.to_string(),
        },
        Some(other) => other.to_string(),
    }
}

fn table(runs: &[RunData]) -> String {
    let mut t = String::from("<table class=\"summary\">\n<tr><th>summary.json</th>");
    for (i, r) in runs.iter().enumerate() {
        let head = if runs.len() > 1 { format!("[{}] {}", i + 1, r.label) } else { r.label.clone() };
        let _ = write!(t, "<th>{}</th>", escape(&head));
    }
    t.push_str("</tr>\n");
    for (k, vals) in rows(runs) {
        let _ = write!(t, "<tr><td>{}</td>", escape(&k));
        for v in vals {
            let _ = write!(t, "<td>{}</td>", escape(&v));
        }
        t.push_str("</tr>\n");
    }
    t.push_str("</table>\n");
    t
}

/// Each fault of each run: what it was and its figures (summary.json `faults`).
fn faults_table(runs: &[RunData]) -> String {
    let cols = [
        "index",
        "description",
        "at_s",
        "detection_latency_s",
        "time_to_topology_s",
        "recovery_time_s",
        "peak_formation_error_m",
    ];
    let mut body = String::new();
    for (i, r) in runs.iter().enumerate() {
        for f in r.summary.get("faults").and_then(Value::as_array).into_iter().flatten() {
            let _ = write!(body, "<tr><td>[{}] {}</td>", i + 1, escape(&r.label));
            for c in cols {
                let _ = write!(body, "<td>{}</td>", escape(&cell(f, &[c])));
            }
            body.push_str("</tr>\n");
        }
    }
    if body.is_empty() {
        return String::new();
    }
    let head: String = cols.iter().map(|c| format!("<th>{c}</th>")).collect();
    format!("<h2>Faults</h2>\n<table class=\"summary\">\n<tr><th>run</th>{head}</tr>\n{body}</table>\n")
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1000px;color:#222}\
table.summary{border-collapse:collapse;font-size:13px;margin-bottom:1em}\
table.summary td,table.summary th{border:1px solid #ccc;padding:2px 8px;text-align:left;vertical-align:top}\
table.summary td{font-family:monospace;word-break:break-all}figure{margin:1.5em 0}\
figcaption{font-size:13px;color:#444;max-width:960px}svg{display:block;max-width:100%;height:auto}\
.missing{color:#a00;font-size:13px}";

/// The whole page.
pub fn page(runs: &[RunData], figures: &[Figure]) -> String {
    let names: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    let title = format!("teleswarm report: {}", names.join(" vs "));
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(&title),
        escape(&title)
    );
    for (i, r) in runs.iter().enumerate() {
        let _ = writeln!(h, "<p>[{}] {}: {}</p>", i + 1, escape(&r.label), escape(&r.dir.display().to_string()));
    }
    h.push_str(&table(runs));
    h.push_str(&faults_table(runs));
    for f in figures {
        let _ = write!(h, "<figure id=\"{}\">\n<h2>{}</h2>\n", f.id, escape(&f.title));
        match (&f.svg, &f.missing) {
            (Some(svg), _) => h.push_str(svg),
            (None, why) => {
                let _ = write!(
                    h,
                    "<p class=\"missing\">not in this run directory: {}</p>",
                    escape(why.as_deref().unwrap_or(""))
                );
            }
        }
        let _ = write!(h, "\n<figcaption>{}</figcaption>\n</figure>\n", escape(&f.caption));
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_null_figure_shows_its_reason() {
        let s = serde_json::json!({"a": null, "b": 0.5, "c": 3, "reasons": {"a": "no pair sampled"}});
        assert_eq!(cell(&s, &["a"]), "n/a (no pair sampled)");
        assert_eq!(cell(&s, &["b"]), "0.5");
        assert_eq!(cell(&s, &["c"]), "3");
        assert_eq!(cell(&s, &["d"]), "-");
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
