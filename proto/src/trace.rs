//! Per-peer trace files, written the same way by every driver so that traces compare bit for bit:
//! `t_s` as exact decimal seconds, then the peer's columns in Rust's shortest round-trip form.

mod decimal;

pub use decimal::push_f64;

use crate::{Peer, SimTime};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

pub struct TraceWriter {
    out: BufWriter<File>,
    row: Vec<f64>,
    /// The row's bytes, written at once.
    line: Vec<u8>,
}

impl TraceWriter {
    /// Creates `dir/<peer>.csv` and writes its header.
    pub fn create(dir: &Path, peer: &dyn Peer) -> std::io::Result<Self> {
        let path = dir.join(format!("{}.csv", peer.id()));
        let mut out = BufWriter::new(File::create(&path)?);
        writeln!(out, "t_s,{}", peer.trace_columns().join(","))?;
        Ok(TraceWriter { out, row: Vec::new(), line: Vec::new() })
    }

    pub fn write(&mut self, now: SimTime, peer: &dyn Peer) -> std::io::Result<()> {
        self.row.clear();
        peer.trace_row(&mut self.row);
        self.line.clear();
        write!(self.line, "{now}")?;
        for &x in &self.row {
            self.line.push(b',');
            push_f64(&mut self.line, x);
        }
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}
