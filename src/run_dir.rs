//! A run's output directory, written all-or-nothing: everything goes to a staging directory next
//! to the target, which replaces the target only when the run has succeeded. A failed run leaves
//! any earlier results in place and no half-written directory behind.

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

pub struct StagedRunDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedRunDir {
    pub fn create(target: &Path) -> Result<Self> {
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
        let name = target.file_name().context("the output directory needs a name")?.to_string_lossy().into_owned();
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging)?;
        }
        std::fs::create_dir_all(staging.join("trace"))
            .with_context(|| format!("cannot create {}", staging.display()))?;
        Ok(StagedRunDir { target: target.to_path_buf(), staging, committed: false })
    }

    pub fn path(&self) -> &Path {
        &self.staging
    }

    pub fn trace_dir(&self) -> PathBuf {
        self.staging.join("trace")
    }

    /// Moves the staged results into place, replacing an earlier run's directory.
    pub fn commit(mut self) -> Result<PathBuf> {
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target)
                .with_context(|| format!("cannot replace {}", self.target.display()))?;
        }
        std::fs::rename(&self.staging, &self.target)
            .with_context(|| format!("cannot move results to {}", self.target.display()))?;
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedRunDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// SHA-256 over every `trace/*.csv` in file-name order: for each file its name, a NUL byte, then
/// its bytes. Equal hashes mean bit-identical traces.
pub fn trace_sha256(trace_dir: &Path) -> Result<String> {
    trace_sha256_except(trace_dir, &[])
}

/// [`trace_sha256`] without the traces of `skip`: a killed peer's trace ends wherever its
/// process was when the signal came (what was still buffered is lost), so it is not hashed.
pub fn trace_sha256_except(trace_dir: &Path, skip: &[teleswarm_proto::PeerId]) -> Result<String> {
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(trace_dir)?.map(|e| e.map(|e| e.path())).collect::<std::io::Result<_>>()?;
    let skipped: Vec<String> = skip.iter().map(|p| format!("{p}.csv")).collect();
    files.retain(|p| {
        p.extension().is_some_and(|e| e == "csv")
            && !skipped.iter().any(|s| p.file_name().is_some_and(|n| n.to_string_lossy() == *s))
    });
    files.sort();
    let mut h = Sha256::new();
    for f in files {
        h.update(f.file_name().unwrap_or_default().as_encoded_bytes());
        h.update([0u8]);
        h.update(std::fs::read(&f).with_context(|| format!("cannot read {}", f.display()))?);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}
