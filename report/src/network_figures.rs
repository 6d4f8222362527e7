//! The network's figures, from summary.json: the delays the links gave (per class of link, as
//! histograms) and the radio energy per peer (bars).

use crate::figures::{Figure, Prepared, series};
use crate::plot::{Axes, Marker, bar_chart, colour, time_chart};
use anyhow::Result;
use serde_json::Value;
use std::collections::BTreeMap;

/// The class of a directed link `src->dst`: what the paper's delays T_m1, T_1m and T_ij are.
fn class(link: &str) -> &'static str {
    match link.split_once("->") {
        Some(("operator", _)) => "operator -> leader (T_m1)",
        Some((_, "operator")) => "leader -> operator (T_1m)",
        _ => "UAV -> UAV (T_ij)",
    }
}

/// Per class: the delay histogram summed over its links (bin width s, counts), and the largest
/// delay bound among them.
fn histograms(summary: &Value) -> BTreeMap<&'static str, (f64, Vec<f64>, f64)> {
    let mut out: BTreeMap<&'static str, (f64, Vec<f64>, f64)> = BTreeMap::new();
    let Some(links) = summary.get("links").and_then(Value::as_object) else { return out };
    for (name, l) in links {
        let h = &l["delay_histogram"];
        let (Some(w), Some(counts)) = (h["bin_width_s"].as_f64(), h["counts"].as_array()) else { continue };
        let entry = out.entry(class(name)).or_insert((w, Vec::new(), 0.0));
        entry.2 = entry.2.max(l["delay_bound_s"].as_f64().unwrap_or(0.0));
        for (i, c) in counts.iter().enumerate() {
            // Re-binned to the class's first width (the same one unless a link overrides it).
            let bin = (((i as f64 + 0.5) * w) / entry.0) as usize;
            if entry.1.len() <= bin {
                entry.1.resize(bin + 1, 0.0);
            }
            entry.1[bin] += c.as_f64().unwrap_or(0.0);
        }
    }
    out
}

/// A histogram as a step line of the fraction of messages per bin, against delay in ms.
fn steps(width_s: f64, counts: &[f64]) -> Vec<(f64, f64)> {
    let total: f64 = counts.iter().sum::<f64>().max(1.0);
    let ms = width_s * 1e3;
    let mut pts = vec![(0.0, 0.0)];
    for (i, c) in counts.iter().enumerate() {
        pts.extend([(i as f64 * ms, c / total), ((i + 1) as f64 * ms, c / total)]);
    }
    pts.push((counts.len() as f64 * ms, 0.0));
    pts
}

/// In wall time, each link's measured minus modelled delay (p50 / p99 / max, ms), for the caption.
fn wall_errors(summary: &Value) -> Vec<String> {
    let Some(links) = summary.get("links").and_then(Value::as_object) else { return Vec::new() };
    links
        .iter()
        .filter_map(|(name, l)| {
            let e = l.get("wall_delay_error_ms")?.as_object()?;
            let f = |k: &str| e.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
            Some(format!("{name} {:.3} / {:.3} / {:.3}", f("p50_ms"), f("p99_ms"), f("max_ms")))
        })
        .collect()
}

fn delays(runs: &[Prepared]) -> Result<Figure> {
    let (mut s, mut markers, mut wall) = (Vec::new(), Vec::new(), Vec::new());
    for (r, p) in runs.iter().enumerate() {
        for (k, (class, (w, counts, bound))) in histograms(&p.run.summary).into_iter().enumerate() {
            let (name, c) = match runs.len() {
                1 => (class.to_string(), colour(k)),
                _ => (format!("{}{}: {class}", p.prefix, p.run.label), colour(r * 3 + k)),
            };
            s.push(series(name, c, steps(w, &counts), false));
            markers.push(Marker {
                t: bound * 1e3,
                label: format!("{}bound {}", p.prefix, &class[..class.find(' ').unwrap_or(0)]),
                colour: c,
            });
        }
        wall.extend(wall_errors(&p.run.summary).into_iter().map(|e| format!("{}{e}", p.prefix)));
    }
    let axes = Axes { x: "delay (ms)", y: "fraction of the messages delivered", size: (960, 320) };
    let svg = time_chart(&axes, &s, &markers, true)?;
    let measured = if wall.is_empty() {
        "In virtual time the measured delay is the modelled one exactly: netem delivers every message at its due instant."
            .to_string()
    } else {
        format!(
            "Wall time: measured minus modelled delay per link, p50 / p99 / max in ms (summary.json wall_delay_error_ms): {}.",
            wall.join("; ")
        )
    };
    Ok(Figure::new(
        "delays",
        "Link delays",
        format!(
            "Paper Figure 13 (the time-varying delays): the modelled delays of the delivered messages, per class of link \
             (summary.json links.*.delay_histogram, summed over the class's links), with each class's delay bound. {measured}"
        ),
        svg,
    ))
}

fn energy_peers(runs: &[Prepared]) -> Result<Figure> {
    let peers: Vec<String> = runs
        .first()
        .and_then(|p| p.run.summary["energy"]["peers"].as_object())
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    let of = |p: &Prepared, key: &str| -> Vec<f64> {
        peers.iter().map(|peer| p.run.summary["energy"]["peers"][peer][key].as_f64().unwrap_or(f64::NAN)).collect()
    };
    let series: Vec<(String, plotters::style::RGBColor, Vec<f64>)> = match runs {
        [p] => vec![("tx".into(), colour(0), of(p, "tx_j")), ("rx".into(), colour(1), of(p, "rx_j"))],
        _ => runs
            .iter()
            .map(|p| {
                let total = of(p, "tx_j").iter().zip(of(p, "rx_j")).map(|(a, b)| a + b).collect();
                (format!("{}{}", p.prefix, p.run.label), p.colour, total)
            })
            .collect(),
    };
    let svg = bar_chart(&Axes { x: "peer", y: "radio energy (J)", size: (960, 300) }, &peers, &series)?;
    Ok(Figure::new(
        "energy-peers",
        "Radio energy per peer",
        "Paper Figure 22 (average communication costs per graph): each peer's radio energy over the run (summary.json \
         energy.peers; one run: transmit and receive, an overlay: their sum per run)."
            .to_string(),
        svg,
    ))
}

/// The network's figures, in page order.
pub fn figures(runs: &[Prepared]) -> Result<Vec<Figure>> {
    Ok(vec![delays(runs)?, energy_peers(runs)?])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_are_summed_per_class() {
        let summary = serde_json::json!({"links": {
            "operator->uav1": {"delay_bound_s": 0.1, "delay_histogram": {"bin_width_s": 0.001, "counts": [0, 2]}},
            "uav1->uav2": {"delay_bound_s": 0.05, "delay_histogram": {"bin_width_s": 0.001, "counts": [1, 1]}},
            "uav2->uav1": {"delay_bound_s": 0.07, "delay_histogram": {"bin_width_s": 0.001, "counts": [3]}},
        }});
        let h = histograms(&summary);
        assert_eq!(h["UAV -> UAV (T_ij)"], (0.001, vec![4.0, 1.0], 0.07));
        assert_eq!(h["operator -> leader (T_m1)"].1, [0.0, 2.0]);
        let s = steps(0.001, &[1.0, 3.0]);
        assert_eq!(s[3], (1.0, 0.75));
    }
}
