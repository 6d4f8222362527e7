//! The trap family of the flux-against-potential study (config/scenarios/traps/, written by
//! tools/trap_scenarios.py; docs/experiments.md "Flux against potential: a trap study"): every
//! file loads and validates, is what the tool writes, and is the geometry its name says; and the
//! study's figures (passed_obstacles, all_passed_at_s, leader_path_to_pass_m) on a run.

mod common;

use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use teleswarm::run::run_scenario;
use teleswarm_agents::obstacles::ObstacleWorld;
use teleswarm_config::{Scenario, ShapeSpec, load_file, load_file_with};

const NAMES: [&str; 8] =
    ["corner-60", "corner-90", "corner-120", "gap-1p5", "gap-3p0", "gap-5p0", "u-trap", "passage-3p0"];

fn traps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/traps")
}

fn load(name: &str) -> Scenario {
    let path = traps_dir().join(format!("{name}.toml"));
    load_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_trap_loads_validates_and_has_one_obstacle_in_the_way_of_a_gathered_swarm() {
    let mut found: Vec<String> = std::fs::read_dir(traps_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    found.sort();
    let mut expected: Vec<String> = NAMES.iter().map(|n| format!("{n}.toml")).collect();
    expected.sort();
    assert_eq!(found, expected, "config/scenarios/traps/ holds exactly the family");
    for name in NAMES {
        let s = load(name);
        assert_eq!(s.name, name);
        // One obstacle, `trap`, so that `obstacles.list[0].flux` is the flux field's one knob.
        assert_eq!(s.obstacles.list.len(), 1, "{name}");
        assert_eq!(s.obstacles.list[0].name, "trap", "{name}");
        // The swarm starts gathered: every UAV at its template position (the leader's at [0, 0, 2]).
        for (i, u) in s.uavs.iter().enumerate() {
            assert_eq!(u.initial_position_m, s.formation.template_m[i], "{name}: uav{}", u.id);
        }
        let world = ObstacleWorld::new(&s.obstacles).unwrap();
        for u in &s.uavs {
            let clearance = world.clearance(&Vector3::from(u.initial_position_m));
            assert!(clearance > 5.0, "{name}: uav{} starts {clearance} m from the obstacle", u.id);
        }
        // The obstacle stands across the path beyond the swarm, every part 20 m tall (z in [-9, 11]),
        // so that the way out is sideways, not over or under.
        let extent = world.farthest_extent_along(0, &Vector3::x());
        assert!((12.2..=18.0).contains(&extent), "{name}: its far side at x = {extent}");
        for part in &s.obstacles.list[0].parts {
            let (z, half) = match part {
                ShapeSpec::Cuboid { center_m, half_extents_m } => (center_m[2], half_extents_m[2]),
                ShapeSpec::Cylinder { center_m, half_height_m, .. } => (center_m[2], *half_height_m),
                ShapeSpec::Ball { .. } => panic!("{name}: no balls in the family"),
            };
            assert_eq!((z - half, z + half), (-9.0, 11.0), "{name}: {part:?}");
        }
        // Every field, every setting of the study is valid on it.
        for field in ["flux", "potential"] {
            for eta in ["0.5", "4"] {
                for rho in ["1", "3"] {
                    let over = [
                        format!("obstacles.field={field}"),
                        format!("obstacles.potential_field.eta={eta}"),
                        format!("obstacles.potential_field.influence_m={rho}"),
                        "obstacles.list[0].flux=24".into(),
                    ];
                    load_file_with(&traps_dir().join(format!("{name}.toml")), &over)
                        .unwrap_or_else(|e| panic!("{name} {over:?}: {e}"));
                }
            }
        }
    }
}

/// Whether the segment from `a` to `b` at the formation's height crosses the obstacle.
fn blocked(world: &ObstacleWorld, a: [f64; 2], b: [f64; 2]) -> bool {
    world.segment_blocked(&Vector3::new(a[0], a[1], 1.0), &Vector3::new(b[0], b[1], 1.0))
}

#[test]
fn each_geometry_is_what_its_name_says() {
    // Corners: the wall across the path blocks every UAV's straight line; the wing leaves its -y
    // end (x = 12, y = -4) at the named interior angle with the wall (which runs along +y).
    for angle in [60.0f64, 90.0, 120.0] {
        let s = load(&format!("corner-{angle}"));
        let world = ObstacleWorld::new(&s.obstacles).unwrap();
        for y in [-1.0, 0.0, 1.0] {
            assert!(blocked(&world, [0.0, y], [20.0, y]), "corner-{angle}: y = {y} is open");
        }
        let cylinders: Vec<[f64; 3]> = s.obstacles.list[0]
            .parts
            .iter()
            .filter_map(|p| match p {
                ShapeSpec::Cylinder { center_m, .. } => Some(*center_m),
                _ => None,
            })
            .collect();
        let (first, last) = (cylinders[0], cylinders[cylinders.len() - 1]);
        assert_eq!([first[0], first[1]], [12.0, -4.0], "corner-{angle}: the wing starts at the vertex");
        let wing = Vector3::new(last[0] - first[0], last[1] - first[1], 0.0);
        assert!((wing.norm() - 4.0).abs() < 2e-3, "corner-{angle}: a 4 m wing, got {}", wing.norm());
        let interior = wing.angle(&Vector3::y()).to_degrees();
        assert!((interior - angle).abs() < 0.05, "corner-{angle}: {interior} degrees");
    }
    // Gaps: the path's centre line is open, and a UAV flying 0.25 m outside the gap's half-width
    // is blocked; so the 1.5 m gap is narrower than the 2 m formation, the others wider.
    for (name, w) in [("gap-1p5", 1.5), ("gap-3p0", 3.0), ("gap-5p0", 5.0)] {
        let world = ObstacleWorld::new(&load(name).obstacles).unwrap();
        assert!(!blocked(&world, [0.0, 0.0], [20.0, 0.0]), "{name}: the centre line is blocked");
        for y in [w / 2.0 - 0.01, -(w / 2.0 - 0.01)] {
            assert!(!blocked(&world, [0.0, y], [20.0, y]), "{name}: y = {y} is blocked");
        }
        for y in [w / 2.0 + 0.25, -(w / 2.0 + 0.25)] {
            assert!(blocked(&world, [0.0, y], [20.0, y]), "{name}: y = {y} is open");
        }
    }
    // The U-trap: a pocket open toward the swarm (its inside reached from x = 0 without crossing
    // anything), closed at the back and on both sides.
    let world = ObstacleWorld::new(&load("u-trap").obstacles).unwrap();
    assert!(!blocked(&world, [0.0, 0.0], [14.0, 0.0]), "the pocket's mouth is open");
    assert!(!blocked(&world, [0.0, 2.5], [15.5, 2.5]) && !blocked(&world, [0.0, -2.5], [15.5, -2.5]));
    for (a, b) in [([14.0, 0.0], [20.0, 0.0]), ([14.0, 0.0], [14.0, 6.0]), ([14.0, 0.0], [14.0, -6.0])] {
        assert!(blocked(&world, a, b), "the pocket is open from {a:?} to {b:?}");
    }
    // The passage: a 3 m corridor, 6 m long: open along its centre line, blocked 1.75 m off it.
    let world = ObstacleWorld::new(&load("passage-3p0").obstacles).unwrap();
    assert!(!blocked(&world, [0.0, 0.0], [20.0, 0.0]) && !blocked(&world, [0.0, 1.49], [20.0, 1.49]));
    assert!(blocked(&world, [0.0, 1.75], [20.0, 1.75]) && blocked(&world, [0.0, -1.75], [20.0, -1.75]));
    assert!((world.farthest_extent_along(0, &Vector3::x()) - 17.8).abs() < 1e-9);
}

#[test]
fn the_checked_in_files_are_what_the_tool_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let tool = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/trap_scenarios.py");
    let Ok(out) = std::process::Command::new("python3").arg(&tool).arg("--out").arg(tmp.path()).output() else {
        return common::skip::skip("the_checked_in_files_are_what_the_tool_writes", "no python3");
    };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for name in NAMES {
        let file = format!("{name}.toml");
        let written = std::fs::read_to_string(tmp.path().join(&file)).unwrap();
        let checked_in = std::fs::read_to_string(traps_dir().join(&file)).unwrap();
        assert!(written == checked_in, "{file} differs from what tools/trap_scenarios.py writes: run it again");
    }
}

/// The leader's trace rows: (t, position).
fn leader_trace(dir: &Path) -> Vec<(f64, Vector3<f64>)> {
    let text = std::fs::read_to_string(dir.join("trace/uav1.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (t, x, y, z) = (col("t_s"), col("x"), col("y"), col("z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            (v[t], Vector3::new(v[x], v[y], v[z]))
        })
        .collect()
}

/// The smallest x over the UAVs at each trace row.
fn rearmost_x(dir: &Path, n: u16) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for id in 1..=n {
        let text = std::fs::read_to_string(dir.join(format!("trace/uav{id}.csv"))).unwrap();
        for (k, l) in text.lines().skip(1).enumerate() {
            let mut f = l.split(',').map(|f| f.parse::<f64>().unwrap());
            let (t, x) = (f.next().unwrap(), f.next().unwrap());
            if id == 1 {
                out.push((t, x));
            } else {
                out[k].1 = out[k].1.min(x);
            }
        }
    }
    out
}

#[test]
fn the_study_figures_of_a_trapped_run_and_of_an_escape_match_the_traces() {
    let tmp = tempfile::tempdir().unwrap();
    let path = traps_dir().join("corner-90.toml");
    let run = |over: &[&str], dir: &Path| {
        let s = load_file_with(&path, &over.iter().map(|o| o.to_string()).collect::<Vec<_>>()).unwrap();
        run_scenario(&s, dir, teleswarm::run::RunMode::INPROC, |_| {}).expect("the run succeeds").0
    };
    let (trapped_dir, escape_dir) = (tmp.path().join("potential"), tmp.path().join("flux"));
    // Measured (seed 1): the potential field stops the leader at x = 10.98 m, 0.81 m from the
    // wall; the flux field with W = 12 takes the swarm round the wall's open end by 69.6 s.
    let trapped = run(&["obstacles.field=potential"], &trapped_dir);
    let escape = run(&["obstacles.field=flux", "obstacles.list[0].flux=12"], &escape_dir);
    for (summary, dir) in [(&trapped, &trapped_dir), (&escape, &escape_dir)] {
        // The path length, recomputed from the leader's trace: sum of |q_{k+1} - q_k|.
        let trace = leader_trace(dir);
        let length: f64 = trace.windows(2).map(|w| (w[1].1 - w[0].1).norm()).sum();
        assert!(
            (summary.leader_path_length_m - length).abs() < 1e-9,
            "{} against {length}",
            summary.leader_path_length_m
        );
        // At least the straight line from start to end.
        assert!(summary.leader_path_length_m >= (trace[trace.len() - 1].1 - trace[0].1).norm());
    }
    assert_eq!(trapped.passed_obstacles, Some(false));
    assert_eq!((trapped.all_passed_at_s, trapped.leader_path_to_pass_m), (None, None));
    assert!(trapped.reasons["leader_path_to_pass_m"].contains("all_passed_at_s is null"), "{:?}", trapped.reasons);
    // Trapped in front of the wall: the leader flew about its 11 m to the wall and no farther.
    assert!((10.0..13.0).contains(&trapped.leader_path_length_m), "{}", trapped.leader_path_length_m);

    assert_eq!(escape.passed_obstacles, Some(true), "{:?}", escape.final_positions_m);
    let passed_at = escape.all_passed_at_s.expect("every UAV got beyond the wall");
    // The passage time against the traces: at the first trace row at or after it every UAV is
    // beyond the obstacle's far side (x = 12.2), one row (20 ms) before it some UAV is not.
    let rear = rearmost_x(&escape_dir, 5);
    let k = rear.iter().position(|&(t, _)| t >= passed_at).unwrap();
    assert!(rear[k].1 > 12.2 && rear[k - 1].1 <= 12.2, "{:?} {:?} at {passed_at}", rear[k - 1], rear[k]);
    // The path to the pass: the trace's length up to the last row at or before it.
    let trace = leader_trace(&escape_dir);
    let to_pass: f64 = trace.windows(2).take_while(|w| w[1].0 <= passed_at).map(|w| (w[1].1 - w[0].1).norm()).sum();
    let figure = escape.leader_path_to_pass_m.unwrap();
    assert!((figure - to_pass).abs() < 1e-9, "{figure} against {to_pass}");
    assert!(figure < escape.leader_path_length_m && figure > 12.2, "{figure}");
}

#[test]
fn the_table_tool_counts_successes_and_takes_medians_over_the_successful_runs_only() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("g-flux");
    std::fs::create_dir(&dir).unwrap();
    let axes = r#"{"axes": [{"key": "obstacles.field", "values": ["flux"]}, {"key": "obstacles.list[0].flux", "values": ["3", "6"]}]}"#;
    std::fs::write(dir.join("sweep.json"), axes).unwrap();
    // W = 3: three passes (medians 40 s and 14 m of 30/40/50 s and 13/14/20 m) and one run that
    // flew through the wall (passed at 20 s, but inside: not a success, left out of the medians).
    // W = 6: no success at all.
    let csv = "\
run,seed,obstacles.field,obstacles.list[0].flux,scenario,field,passed_obstacles,all_passed_at_s,leader_path_to_pass_m,min_obstacle_clearance_m,wall_time_s
0,1,flux,3,g,flux,true,30,13,0.5,1
1,2,flux,3,g,flux,true,50,20,0.7,1
2,3,flux,3,g,flux,true,40,14,0.6,1
3,4,flux,3,g,flux,false,20,9,-0.2,1
4,1,flux,6,g,flux,false,,,2.5,1
";
    std::fs::write(dir.join("sweep.csv"), csv).unwrap();
    let tool = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/trap_table.py");
    let Ok(out) = std::process::Command::new("python3").arg(&tool).arg(&dir).output() else {
        return common::skip::skip(
            "the_table_tool_counts_successes_and_takes_medians_over_the_successful_runs_only",
            "no python3",
        );
    };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("| g | flux | W=3 | 4 | 3 | 0.75 | 1 | 40.0 (30.0..50.0) | 14.0 (13.0..20.0) | -0.200 |"),
        "{text}"
    );
    assert!(text.contains("| g | flux | W=6 | 1 | 0 | 0.00 | 0 | - | - | 2.500 |"), "{text}");
    // The best-of table: 0.75, reached by one of the two settings.
    assert!(text.contains("| g | 0.75 (1 of 2) |"), "{text}");
}
