//! `teleswarm plan --secure DIR`: a run's credentials for `[security] mode = "mtls"`
//! (docs/scenario.md, "Security"). One CA, and for each participant (netem, the operator, every
//! UAV, the recorder of `teleswarm run`, one observer and one live input device) a certificate signed by it whose common
//! name is the participant's id, the name the access control grants by, with its private key.
//!
//! Everything goes flat into DIR (`ca.pem`, `ca.key`, `<id>.pem`, `<id>.key`), which
//! `credentials = "DIR"` can name as it is on a single host; the plan says which files each host
//! needs. `ca.key` signs new certificates and stays with whoever makes them, on no host of the
//! run. Nothing is ever overwritten: an existing file refuses the whole set before anything is
//! written.

use anyhow::{Context, Result, bail};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose,
};
use std::path::{Path, PathBuf};
use teleswarm_config::{Scenario, ca_file, identity_files};
use teleswarm_runner::acl::{INPUT, OBSERVER, RECORDER};

/// The participants that get a certificate, in the order they are written.
pub fn participants(s: &Scenario) -> Vec<String> {
    s.participant_ids().into_iter().chain([RECORDER, OBSERVER, INPUT].map(String::from)).collect()
}

/// One file to write: its path, its text, and whether it is a secret (mode 0600).
struct Pending {
    path: PathBuf,
    text: String,
    secret: bool,
}

fn certificate_of(name: &str, issuer: &Issuer<'_, KeyPair>) -> Result<(String, String)> {
    let key = KeyPair::generate()?;
    let mut params = CertificateParams::new(vec![name.to_string()])?;
    params.distinguished_name.push(DnType::CommonName, name);
    params.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    let cert = params.signed_by(&key, issuer)?;
    Ok((cert.pem(), key.serialize_pem()))
}

/// Makes the CA and every participant's certificate of `s`, and writes them to `dir` (made if
/// needed). Returns the files written.
pub fn write_credentials(s: &Scenario, dir: &Path) -> Result<Vec<PathBuf>> {
    let ca_key = KeyPair::generate()?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.distinguished_name.push(DnType::CommonName, format!("teleswarm CA of scenario {}", s.name));
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    let ca_pem = ca.self_signed(&ca_key)?.pem();
    let mut files = vec![Pending { path: ca_file(dir), text: ca_pem, secret: false }];
    files.push(Pending { path: dir.join("ca.key"), text: ca_key.serialize_pem(), secret: true });
    let issuer = Issuer::new(ca, ca_key);
    for name in participants(s) {
        let (cert, key) = certificate_of(&name, &issuer)?;
        let (cert_path, key_path) = identity_files(dir, &name);
        files.push(Pending { path: cert_path, text: cert, secret: false });
        files.push(Pending { path: key_path, text: key, secret: true });
    }
    if let Some(f) = files.iter().find(|f| f.path.exists()) {
        bail!(
            "--secure: `{}` exists; credentials are never overwritten: name a new or empty directory",
            f.path.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("--secure: cannot make `{}`", dir.display()))?;
    for f in &files {
        write_new(f).with_context(|| format!("--secure: cannot write `{}`", f.path.display()))?;
    }
    Ok(files.into_iter().map(|f| f.path).collect())
}

/// Writes a file that must not exist yet (create_new), private keys readable by their owner only.
fn write_new(f: &Pending) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mode = if f.secret { 0o600 } else { 0o644 };
    let mut file = std::fs::OpenOptions::new().write(true).create_new(true).mode(mode).open(&f.path)?;
    file.write_all(f.text.as_bytes())
}
