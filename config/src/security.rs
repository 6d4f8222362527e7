//! The optional `[security]` section: mutual TLS between every participant of a run, and the
//! Zenoh access control that goes with it (docs/scenario.md, "Security").
//!
//! ```toml
//! [security]
//! mode = "mtls"
//! credentials = "credentials"   # ca.pem, and <peer>.pem + <peer>.key for each participant
//! ```
//!
//! Each participant proves who it is with a certificate signed by the run's CA whose common name
//! is its id (`netem`, `operator`, `uav1`.., `recorder`, `observer`); the access control that every
//! session enforces (teleswarm-runner's `acl.rs`) grants publications by that name.

use crate::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the run's sessions authenticate each other.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SecurityMode {
    /// Plain TCP, no authentication, no access control.
    #[default]
    None,
    /// TLS with a client certificate on both sides, and access control by certificate name.
    Mtls,
}

/// The `[security]` section.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Security {
    #[serde(default)]
    pub mode: SecurityMode,
    /// The directory of credentials (relative to the scenario file): `ca.pem`, and `<id>.pem`,
    /// `<id>.key` for each participant that runs on this host.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub credentials: Option<PathBuf>,
}

impl Security {
    /// No `[security]` section: nothing to write back.
    pub fn is_default(&self) -> bool {
        *self == Security::default()
    }
}

/// What one session needs to join a run in `mtls` mode: plain paths and names, so that this crate
/// names them without linking Zenoh (teleswarm-runner's session opens them).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsIdentity {
    /// This session's id, its certificate's common name.
    pub me: String,
    /// The run's peers (`netem`, `operator`, `uav<N>`), for the access control.
    pub peers: Vec<String>,
    /// The CA every certificate of the run is signed by.
    pub ca: PathBuf,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
}

/// The file names inside a credentials directory.
pub fn ca_file(dir: &Path) -> PathBuf {
    dir.join("ca.pem")
}

/// `<id>.pem` and `<id>.key` inside a credentials directory.
pub fn identity_files(dir: &Path, id: &str) -> (PathBuf, PathBuf) {
    (dir.join(format!("{id}.pem")), dir.join(format!("{id}.key")))
}

impl TlsIdentity {
    /// The first of its files that is missing, as one error naming it and how to make it.
    pub fn check_files(&self) -> Result<(), String> {
        for f in [&self.ca, &self.certificate, &self.private_key] {
            if !f.is_file() {
                return Err(format!(
                    "security.credentials: `{}` is missing (`{}` needs ca.pem, {me}.pem and {me}.key; \
                     `teleswarm plan --secure DIR` makes them)",
                    f.display(),
                    self.ca.parent().unwrap_or(Path::new(".")).display(),
                    me = self.me,
                ));
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// The peers of the run by id, as certificates name them: netem, the operator, the UAVs.
    pub fn participant_ids(&self) -> Vec<String> {
        ["netem".to_string(), "operator".to_string()]
            .into_iter()
            .chain(self.uav_ids().into_iter().map(|id| format!("uav{id}")))
            .collect()
    }

    /// The TLS identity of `me` (a peer, `recorder` or `observer`) in `mtls` mode; `None` in an
    /// open run.
    pub fn tls_identity(&self, me: &str) -> Option<TlsIdentity> {
        let dir = match (self.security.mode, &self.security.credentials) {
            (SecurityMode::Mtls, Some(dir)) => dir,
            _ => return None,
        };
        let (certificate, private_key) = identity_files(dir, me);
        Some(TlsIdentity {
            me: me.to_string(),
            peers: self.participant_ids(),
            ca: ca_file(dir),
            certificate,
            private_key,
        })
    }

    /// [`Scenario::tls_identity`] with its files checked: one error naming the first missing.
    pub fn checked_tls_identity(&self, me: &str) -> Result<Option<TlsIdentity>, String> {
        let id = self.tls_identity(me);
        if let Some(id) = &id {
            id.check_files()?;
        }
        Ok(id)
    }
}

/// Validation: `mtls` names its credentials, whose CA is there; `none` names none.
pub(crate) fn validate(s: &Scenario) -> Result<(), (String, String)> {
    match (s.security.mode, &s.security.credentials) {
        (SecurityMode::None, None) => Ok(()),
        (SecurityMode::None, Some(_)) => Err((
            "security.credentials".into(),
            "is read only with mode = \"mtls\" (mode is \"none\": set mode = \"mtls\" or drop credentials)".into(),
        )),
        (SecurityMode::Mtls, None) => Err((
            "security.credentials".into(),
            "mode = \"mtls\" needs the directory of credentials (`teleswarm plan --secure DIR` writes one)".into(),
        )),
        (SecurityMode::Mtls, Some(dir)) if !ca_file(dir).is_file() => Err((
            "security.credentials".into(),
            format!(
                "`{}` has no ca.pem (the run's CA certificate; `teleswarm plan --secure DIR` writes one)",
                dir.display()
            ),
        )),
        (SecurityMode::Mtls, Some(_)) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use crate::{DEFAULT_SCENARIO_TOML, load_str};
    use std::path::Path;

    fn load(section: &str, base: &Path) -> Result<crate::Scenario, crate::ConfigError> {
        load_str(&format!("{DEFAULT_SCENARIO_TOML}\n[security]\n{section}\n"), "s.toml", base)
    }

    #[test]
    fn mtls_needs_its_credentials_and_none_takes_none() {
        let tmp = tempfile::tempdir().unwrap();
        let e = load("mode = \"mtls\"", tmp.path()).unwrap_err();
        assert_eq!(e.key, "security.credentials");
        assert!(e.problem.contains("teleswarm plan --secure"), "{e}");
        let e = load("mode = \"mtls\"\ncredentials = \"creds\"", tmp.path()).unwrap_err();
        assert!(e.problem.contains("has no ca.pem") && e.problem.contains("creds"), "{e}");
        let e = load("credentials = \"creds\"", tmp.path()).unwrap_err();
        assert!(e.problem.contains("only with mode = \"mtls\""), "{e}");
        let e = load("mode = \"tls\"", tmp.path()).unwrap_err();
        assert!(e.to_string().contains("mtls"), "the allowed modes are named: {e}");
    }

    #[test]
    fn a_relative_directory_is_the_scenario_files_and_names_each_participants_files() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::create_dir(tmp.path().join("creds")).unwrap();
        std::fs::write(tmp.path().join("creds/ca.pem"), "x").unwrap();
        let s = load("mode = \"mtls\"\ncredentials = \"creds\"", tmp.path()).unwrap();
        let id = s.tls_identity("uav3").unwrap();
        let dir = std::fs::canonicalize(tmp.path().join("creds")).unwrap();
        assert_eq!(
            (id.ca, id.certificate.clone(), id.private_key),
            (dir.join("ca.pem"), dir.join("uav3.pem"), dir.join("uav3.key"))
        );
        assert_eq!(id.peers, ["netem", "operator", "uav1", "uav2", "uav3", "uav4", "uav5"]);
        let e = s.tls_identity("uav3").unwrap().check_files().unwrap_err();
        assert!(e.contains(&id.certificate.display().to_string()), "the missing file is named: {e}");
        assert!(s.zenoh_endpoints("netem").tls.is_some());
        // The resolved scenario keeps the section, with the directory made absolute.
        let again = load_str(&s.to_toml(), "resolved.toml", Path::new("/")).unwrap();
        assert_eq!(again.security, s.security);
    }

    #[test]
    fn the_default_scenario_is_open_and_writes_no_section() {
        let s = crate::default_scenario();
        assert!(s.tls_identity("netem").is_none() && s.zenoh_endpoints("uav1").tls.is_none());
        assert!(!s.to_toml().contains("[security]"));
    }
}
