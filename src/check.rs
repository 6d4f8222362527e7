//! `teleswarm check`: the scenario is valid, and Theorem 1 holds (or fails) with these margins.

use std::fmt::Write;
use teleswarm_config::Scenario;
use teleswarm_config::stability::{StabilityReport, full_graph, theorem1};

pub struct CheckOutcome {
    pub report: StabilityReport,
    pub text: String,
    /// The process exit status: non-zero when a condition fails, unless the scenario says it is
    /// meant to be unstable.
    pub exit_code: i32,
}

pub fn check(s: &Scenario, source: &str) -> CheckOutcome {
    let graph = full_graph(s);
    let report = theorem1(s, &graph);
    let mut t = String::new();
    let _ = writeln!(t, "{source}: valid scenario `{}` ({} UAVs, topology full)", s.name, s.uavs.len());
    let _ = writeln!(
        t,
        "Theorem 1 with P = {} I, Q = {} I, delta = {}, epsilon = {}:",
        s.stability.p, s.stability.q, s.stability.delta, s.stability.epsilon
    );
    for c in &report.master {
        let _ = writeln!(t, "  {:<4} {}  value {:+.4}, margin {:+.4}", verdict(c.holds()), c.label, c.value, -c.value);
    }
    let _ = writeln!(
        t,
        "  position gain in the vertex conditions: {:.4} = {}",
        report.position_gain, report.position_gain_note
    );
    let _ = writeln!(t, "  per vertex: beta_i > required (margin = beta_i - required)");
    let _ = writeln!(t, "    {:<22} {:<26} {:<26}", "", "paper (45)", "conservative");
    let _ = writeln!(
        t,
        "    {:<6} {:>6} {:>8} {:>12} {:>8} {:<4} {:>12} {:>8} {:<4}",
        "vertex", "degree", "beta", "required", "margin", "", "required", "margin", ""
    );
    for v in &report.vertices {
        let _ = writeln!(
            t,
            "    {:<6} {:>6} {:>8.3} {:>12.3} {:>+8.3} {:<4} {:>12.3} {:>+8.3} {:<4}",
            format!("uav{}", v.id),
            v.degree,
            v.beta,
            v.paper_required,
            v.paper_margin(),
            verdict(v.paper_margin() > 0.0),
            v.conservative_required,
            v.conservative_margin(),
            verdict(v.conservative_margin() > 0.0),
        );
    }
    let holds = report.all_hold();
    let exit_code = match (holds, s.stability.expect_unstable) {
        (true, _) => {
            let _ = writeln!(t, "all conditions hold");
            0
        }
        (false, true) => {
            let _ = writeln!(t, "some conditions fail, as the scenario expects (stability.expect_unstable = true)");
            0
        }
        (false, false) => {
            let _ = writeln!(t, "some conditions FAIL (set stability.expect_unstable = true if this is intended)");
            1
        }
    };
    CheckOutcome { report, text: t, exit_code }
}

fn verdict(ok: bool) -> &'static str {
    if ok { "ok" } else { "FAIL" }
}
