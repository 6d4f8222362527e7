//! The bootstrap graph as flown: before the first switch every UAV sends its state to exactly the
//! listeners config's `bootstrap_arcs` gives it (the trace's `links_out` column).

use std::collections::BTreeMap;
use std::path::Path;
use teleswarm::InProcessDriver;
use teleswarm_config::{Bootstrap, Scenario, bootstrap_arcs};

/// Each UAV's `links_out` on the last row of its trace.
fn links_out(trace_dir: &Path, s: &Scenario) -> BTreeMap<u16, usize> {
    s.uav_ids()
        .into_iter()
        .map(|id| {
            let text = std::fs::read_to_string(trace_dir.join(format!("uav{id}.csv"))).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let col = header.iter().position(|c| *c == "links_out").expect("a links_out column");
            let last = text.lines().last().unwrap();
            (id, last.split(',').nth(col).unwrap().parse::<f64>().unwrap() as usize)
        })
        .collect()
}

fn flown(s: &Scenario) -> BTreeMap<u16, usize> {
    let tmp = tempfile::tempdir().unwrap();
    InProcessDriver::new(s).unwrap().run(tmp.path(), |_| {}).unwrap();
    links_out(tmp.path(), s)
}

fn planned(s: &Scenario) -> BTreeMap<u16, usize> {
    let arcs = bootstrap_arcs(s);
    s.uav_ids().into_iter().map(|id| (id, arcs.iter().filter(|a| a.source == id).count())).collect()
}

#[test]
fn a_swarm_of_twelve_boots_on_its_nearest_neighbours_and_full_stays_available() {
    // 0.5 s: well before the first switch (negotiation.switch_delay_s = 3.8 s).
    let mut s = teleswarm::bench::grid_scenario(12, 0.5);
    let nearest = flown(&s);
    assert_eq!(nearest, planned(&s));
    let total: usize = nearest.values().sum();
    assert!((6 * 12..12 * 11).contains(&total), "{total} arcs");
    s.negotiation.bootstrap = Bootstrap::Full;
    let full = flown(&s);
    assert!(full.values().all(|&n| n == 11), "{full:?}");
}
