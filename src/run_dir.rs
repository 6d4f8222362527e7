//! A run's output directory, written all-or-nothing: everything goes to a staging directory next
//! to the target (`.<name>.partial-<pid>`), which becomes the target only when the run has
//! succeeded. A failed or interrupted run leaves any earlier results in place and no half-written
//! directory behind:
//!
//! - an error or a panic (unwinding) drops the [`StagedRunDir`], which removes the staging;
//! - SIGINT or SIGTERM: the handler of [`crate::interrupt`] removes it before exiting;
//! - SIGKILL (or an abort) reaches no code of this process: a janitor (`sh`, started with the
//!   staging, reading a pipe that only this process holds) sees the pipe close and removes it.
//!
//! An existing target is never deleted unless asked ([`Existing::Replace`], `--force`), and then
//! only when it looks like a run directory ([`looks_like_a_run`]).

use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// What [`StagedRunDir`] does when the target exists and is not empty.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Existing {
    /// Refuse, before anything runs and again when committing.
    Refuse,
    /// Replace it once the run has succeeded (`--force`), if it looks like a run directory.
    Replace,
}

/// A staging directory that becomes the target on [`StagedRunDir::commit`].
pub struct StagedRunDir {
    target: PathBuf,
    staging: PathBuf,
    existing: Existing,
    committed: bool,
    janitor: Option<Child>,
    _on_signal: crate::interrupt::StagingGuard,
}

/// Whether `dir` is missing or an empty directory.
fn absent_or_empty(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(mut entries) => entries.next().is_none(),
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
    }
}

/// Whether `dir` holds what a run writes (`scenario.toml` and `summary.json`): `--force` replaces
/// such a directory and nothing else, so a mistyped `--out ~ --force` deletes nothing.
pub fn looks_like_a_run(dir: &Path) -> bool {
    dir.join("scenario.toml").is_file() && dir.join("summary.json").is_file()
}

/// Checks that `target` may receive a run's results; the error says what is there and what is
/// allowed. [`StagedRunDir`] checks it too; callers may check first, before announcing a run.
pub fn check_target(target: &Path, existing: Existing) -> Result<()> {
    if target.exists() && !target.is_dir() {
        bail!("--out {}: exists and is not a directory; nothing was run", target.display());
    }
    if absent_or_empty(target) {
        return Ok(());
    }
    match existing {
        Existing::Refuse => bail!(
            "--out {}: exists and is not empty; nothing was run (choose another --out, or pass --force to \
             replace that run's results once the new run has succeeded)",
            target.display()
        ),
        Existing::Replace if !looks_like_a_run(target) => bail!(
            "--out {}: is not empty and is not a run directory (no scenario.toml and summary.json); \
             --force replaces only an earlier run's directory, so nothing was run",
            target.display()
        ),
        Existing::Replace => Ok(()),
    }
}

/// Starts the janitor: `sh` waits for its stdin to close, then removes `staging`. Only this
/// process holds the pipe's write end (close-on-exec, so no peer inherits it); on a normal end
/// the janitor is killed first and removes nothing.
fn janitor(staging: &Path) -> Option<Child> {
    Command::new("sh")
        .args(["-c", "trap '' INT TERM HUP; read -r _; rm -rf -- \"$1\" || { sleep 1; rm -rf -- \"$1\"; }"])
        .arg("teleswarm-janitor")
        .arg(staging)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .ok()
}

impl StagedRunDir {
    /// Stages a run for `target`, refusing a non-empty `target`.
    pub fn create(target: &Path) -> Result<Self> {
        Self::create_with(target, Existing::Refuse)
    }

    /// Stages a run for `target`; `existing` says what to do if it is there and not empty.
    pub fn create_with(target: &Path, existing: Existing) -> Result<Self> {
        check_target(target, existing)?;
        crate::interrupt::install();
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
        let name = target.file_name().context("the output directory needs a name")?.to_string_lossy().into_owned();
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging)?;
        }
        // Registered before it exists: a signal from here on removes it.
        let on_signal = crate::interrupt::register_staging(&staging);
        let mut staged = StagedRunDir {
            target: target.to_path_buf(),
            staging,
            existing,
            committed: false,
            janitor: None,
            _on_signal: on_signal,
        };
        std::fs::create_dir_all(staged.trace_dir())
            .with_context(|| format!("cannot create {}", staged.staging.display()))?;
        staged.janitor = janitor(&staged.staging);
        Ok(staged)
    }

    /// The staging directory, where everything is written.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The staging directory's `trace/`.
    pub fn trace_dir(&self) -> PathBuf {
        self.staging.join("trace")
    }

    /// Moves the staged results into place. A non-empty target is refused again (it may have
    /// appeared during the run) unless replacing was asked for; then the old directory is
    /// renamed aside first, so that the target never holds a mix, and deleted once the new one
    /// is in place.
    pub fn commit(mut self) -> Result<PathBuf> {
        check_target(&self.target, self.existing)?;
        let aside = if absent_or_empty(&self.target) {
            if self.target.exists() {
                // Empty: remove_dir refuses anything else, so nothing can be lost here.
                std::fs::remove_dir(&self.target)
                    .with_context(|| format!("cannot replace {}", self.target.display()))?;
            }
            None
        } else {
            let name =
                self.staging.file_name().unwrap_or_default().to_string_lossy().replace(".partial-", ".replaced-");
            let aside = self.staging.with_file_name(name);
            std::fs::rename(&self.target, &aside)
                .with_context(|| format!("cannot move the earlier {} aside", self.target.display()))?;
            Some(aside)
        };
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if let Some(aside) = &aside {
                let _ = std::fs::rename(aside, &self.target); // put the earlier run back
            }
            return Err(e).with_context(|| format!("cannot move results to {}", self.target.display()));
        }
        self.committed = true;
        if let Some(aside) = aside {
            std::fs::remove_dir_all(&aside).with_context(|| {
                format!("the results are in {}, but cannot delete {}", self.target.display(), aside.display())
            })?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for StagedRunDir {
    fn drop(&mut self) {
        // The janitor first: from now on this process is the one that cleans up.
        if let Some(mut j) = self.janitor.take() {
            let _ = j.kill();
            let _ = j.wait();
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn earlier_run(dir: &Path) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("scenario.toml"), "old").unwrap();
        std::fs::write(dir.join("summary.json"), "old").unwrap();
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_target_that_appears_during_the_run_is_not_replaced() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let staged = StagedRunDir::create(&out).unwrap();
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("mine"), "keep").unwrap();
        let err = staged.commit().unwrap_err().to_string();
        assert!(err.contains("not empty") && err.contains("--force"), "{err}");
        assert_eq!(std::fs::read_to_string(out.join("mine")).unwrap(), "keep");
        assert_eq!(names(tmp.path()), ["out"], "no staging left");
    }

    #[test]
    fn replacing_keeps_the_earlier_run_until_the_new_one_is_committed() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        earlier_run(&out);
        // A run that fails: dropped uncommitted.
        drop(StagedRunDir::create_with(&out, Existing::Replace).unwrap());
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "old");
        let staged = StagedRunDir::create_with(&out, Existing::Replace).unwrap();
        std::fs::write(staged.path().join("summary.json"), "new").unwrap();
        staged.commit().unwrap();
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "new");
        assert_eq!(names(tmp.path()), ["out"], "the earlier run is not left aside");
    }

    #[test]
    fn a_panic_during_the_run_leaves_no_staging() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let r = std::panic::catch_unwind(|| {
            let staged = StagedRunDir::create(&out).unwrap();
            std::fs::write(staged.trace_dir().join("uav1.csv"), "t\n").unwrap();
            panic!("mid-run");
        });
        assert!(r.is_err());
        assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    }

    /// What a SIGKILL of this process does to the janitor's pipe: it closes.
    #[test]
    fn the_janitor_removes_the_staging_when_its_pipe_closes() {
        let tmp = tempfile::tempdir().unwrap();
        let mut staged = StagedRunDir::create(&tmp.path().join("out")).unwrap();
        let staging = staged.path().to_path_buf();
        let janitor = staged.janitor.as_mut().expect("sh is there");
        drop(janitor.stdin.take());
        let status = janitor.wait().unwrap();
        assert!(status.success() && !staging.exists(), "{status}");
        drop(staged);
    }
}
