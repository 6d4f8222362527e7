//! teleswarm: the CLI's library. It assembles peers from a scenario, drives them, measures the run
//! and writes its outputs. The peers themselves live in their own crates and know nothing of this.

pub mod bench;
pub mod check;
pub mod compare;
pub mod credentials;
pub mod driver;
pub mod evaluation;
pub mod fault_report;
pub mod information_age;
pub mod interrupt;
pub mod keyboard;
pub mod launcher;
pub mod link_usage;
pub mod metrics;
pub mod passage;
pub mod path_length;
pub mod plan;
pub mod run;
pub mod run_dir;
pub mod run_result;
pub mod scale_bench;
pub mod summary;
pub mod sweep;
pub mod topology_cmd;
pub mod trace_table;
pub mod tracking;
pub mod view;

pub use driver::inproc::InProcessDriver;
pub use run_result::RunResult;
