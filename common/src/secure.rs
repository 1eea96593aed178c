//! Secure mode: per-run credentials, mutual TLS, and the access control that binds each
//! agent's login and certificate to its own UAV's keys.
//!
//! A secure run's folder (`launch credentials`, or `<out>/secure/` of `launch run --secure`):
//!
//! ```text
//! access.json        the run id and UAV count the credentials were made for, the host names
//!                    the world's certificate carries and when the certificates expire
//! dictionary.txt     agent<k>:<password>, one line per UAV: the world checks logins against it
//! ca.crt             the run's own certificate authority (its private key is never written)
//! world.crt/.key     the world's certificate (common name `world`, the hosts above) and key
//! agent-<k>.json5    agent k's login, a zenoh configuration fragment (transport/auth/usrpwd)
//! agent-<k>.crt/.key agent k's client certificate (common name `agent<k>`) and key
//! ```
//!
//! Every file is readable by its owner only (mode 0600). The world, which is the zenoh
//! router, listens on TLS only and takes a connection only from a client whose certificate
//! the run's authority signed (mutual TLS, in the handshake); the session must then log in
//! as one of the dictionary's users. Its access control (default deny, enforced per
//! transport at the router) applies a policy only to a transport whose login **and**
//! certificate's common name are both `agent<k>`, and lets it:
//!
//! | flow | message | key |
//! |---|---|---|
//! | ingress | put | `swarm/<run>/uav/<k>/cmd` |
//! | ingress | declare_subscriber | `swarm/<run>/uav/<k>/obs` |
//! | ingress | query | `swarm/<run>/join/<k>` |
//! | ingress | liveliness_token | `swarm/<run>/uav/<k>/alive` |
//! | ingress | declare_liveliness_subscriber | `swarm/<run>/world/alive` |
//! | egress | put | `swarm/<run>/uav/<k>/obs` |
//! | egress | reply | `swarm/<run>/join/<k>` |
//! | egress | declare_subscriber, declare_queryable, liveliness_token | the world's own: `uav/*/cmd`, `join/**`, `world/alive` |
//!
//! and nothing else. The egress declarations tell an agent's session that the world listens
//! (a client only sends what someone subscribes to); they carry no data. The world's own
//! session is the router itself, not a transport, so the access control does not apply to it.

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, ensure, Context, Result};
use rand::distributions::{Alphanumeric, DistString};
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa, KeyPair,
    KeyUsagePurpose,
};
use serde::{Deserialize, Serialize};

use crate::intent::UavId;
use crate::protocol::keys::RunId;

/// The manifest of a secure run's folder.
pub const MANIFEST_FILE: &str = "access.json";
/// The user/password dictionary the world checks logins against.
pub const DICTIONARY_FILE: &str = "dictionary.txt";
/// Characters of every generated password (alphanumeric: about 190 bits).
pub const PASSWORD_LEN: usize = 32;
/// The run's certificate authority: the one certificate the world and the agents trust.
pub const CA_FILE: &str = "ca.crt";
/// The world's certificate, presented to every agent.
pub const WORLD_CERT_FILE: &str = "world.crt";
/// The world's private key.
pub const WORLD_KEY_FILE: &str = "world.key";
/// The common name of the world's certificate.
pub const WORLD_COMMON_NAME: &str = "world";
/// The names the world's certificate always carries: agents on the world's machine.
pub const LOCAL_HOSTS: [&str; 3] = ["localhost", "127.0.0.1", "::1"];
/// How far back a certificate is valid from, so that a machine whose clock is somewhat behind
/// the one that made it still takes it.
pub const CLOCK_SKEW: Duration = Duration::from_secs(3600);

/// What a secure run's folder was made for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The run id every key of the access control is namespaced with.
    pub run: String,
    /// UAVs 0..uavs, one login and one certificate each.
    pub uavs: usize,
    /// The host names and addresses the world's certificate is valid for: an agent's
    /// `--endpoint tls/<host>:<port>` must use one of them.
    pub hosts: Vec<String>,
    /// When every certificate of the folder expires, in seconds since 1970 (UTC).
    pub expires: u64,
}

/// What [`generate`] makes besides the logins.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// Further names of the world's machine (DNS names or IP addresses) that agents connect
    /// to, besides [`LOCAL_HOSTS`].
    pub hosts: Vec<String>,
    /// How long the certificates are valid.
    pub valid_for: Duration,
}

impl Options {
    /// The local hosts only, valid for `valid_for`.
    pub fn local(valid_for: Duration) -> Self {
        Self { hosts: Vec::new(), valid_for }
    }
}

impl Manifest {
    /// Refuses credentials made for another run or another fleet.
    pub fn check(&self, dir: &Path, run: &RunId, uavs: usize) -> Result<()> {
        ensure!(
            self.run == run.as_str(),
            "the credentials in {} were made for run {:?}, not {:?}: start the world with --run {} or generate \
             credentials for this run (`launch credentials <scenario> --run {} --out <folder>`)",
            dir.display(),
            self.run,
            run.as_str(),
            self.run,
            run.as_str()
        );
        ensure!(
            self.uavs == uavs,
            "the credentials in {} are for {} UAVs, the scenario has {uavs}: generate them from this scenario",
            dir.display(),
            self.uavs
        );
        self.check_expiry(dir, SystemTime::now())
    }

    /// Refuses certificates that have expired by `now` (the agents' would be refused in the
    /// handshake, one by one, with nothing more than a TLS error).
    pub fn check_expiry(&self, dir: &Path, now: SystemTime) -> Result<()> {
        let now = now.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
        ensure!(
            now < self.expires,
            "the certificates in {} expired {} ago: generate fresh credentials (`launch credentials`, \
             `--valid-days` sets how long they last)",
            dir.display(),
            human_duration(now - self.expires)
        );
        Ok(())
    }
}

fn human_duration(secs: u64) -> String {
    match secs {
        s if s < 120 => format!("{s} s"),
        s if s < 7200 => format!("{} min", s / 60),
        s if s < 172_800 => format!("{} h", s / 3600),
        s => format!("{} days", s / 86_400),
    }
}

/// One agent's login.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Login {
    pub user: String,
    pub password: String,
}

/// `agent-<k>.json5`: a zenoh configuration fragment, so that the same file also works as
/// `--zenoh-config` for a plain zenoh client.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AgentFile {
    transport: TransportFile,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransportFile {
    auth: AuthFile,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AuthFile {
    usrpwd: Login,
}

/// The zenoh user name of the agent flying UAV `id`.
pub fn username(id: UavId) -> String {
    format!("agent{id}")
}

/// Agent `id`'s credentials file in `dir`.
pub fn agent_file(dir: &Path, id: UavId) -> PathBuf {
    dir.join(format!("agent-{id}.json5"))
}

/// Agent `id`'s certificate in `dir`.
pub fn agent_cert_file(dir: &Path, id: UavId) -> PathBuf {
    dir.join(format!("agent-{id}.crt"))
}

/// Agent `id`'s private key in `dir`.
pub fn agent_key_file(dir: &Path, id: UavId) -> PathBuf {
    dir.join(format!("agent-{id}.key"))
}

/// The files agent `id` needs, and nothing else of the folder: its login, its certificate
/// and key, and the run's authority.
pub fn agent_files(dir: &Path, id: UavId) -> [PathBuf; 4] {
    [agent_file(dir, id), agent_cert_file(dir, id), agent_key_file(dir, id), dir.join(CA_FILE)]
}

/// The files the world needs: the manifest, the dictionary, its certificate and key, and the
/// run's authority (no agent's key).
pub fn world_files(dir: &Path) -> [PathBuf; 5] {
    [MANIFEST_FILE, DICTIONARY_FILE, WORLD_CERT_FILE, WORLD_KEY_FILE, CA_FILE].map(|f| dir.join(f))
}

/// Refuses a host name no certificate can carry, naming it.
pub fn check_host(host: &str) -> Result<()> {
    if host.parse::<std::net::IpAddr>().is_ok() {
        return Ok(());
    }
    let label_ok = |l: &str| {
        !l.is_empty()
            && l.len() <= 63
            && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
            && !l.starts_with('-')
            && !l.ends_with('-')
    };
    ensure!(
        !host.is_empty() && host.len() <= 253 && host.split('.').all(label_ok),
        "{host:?} is neither an IP address nor a DNS name: give the name or address agents connect to, such as \
         world or 10.0.0.5"
    );
    Ok(())
}

/// Whether [`generate`] may replace credentials already in the folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse: agents elsewhere may hold the old ones.
    Keep,
    /// Replace them (a `launch run --secure` makes fresh ones for every run).
    Replace,
}

/// Writes fresh random credentials for UAVs `0..uavs` of `run` into `dir` (created with
/// mode 0700; every file 0600): logins, and a new certificate authority that signs the world's
/// certificate and one client certificate per UAV. The authority's private key is dropped
/// once they are signed, so nothing can add a certificate to this run later.
pub fn generate(dir: &Path, run: &RunId, uavs: usize, existing: Existing, options: &Options) -> Result<Manifest> {
    let manifest_path = dir.join(MANIFEST_FILE);
    if existing == Existing::Keep && manifest_path.exists() {
        bail!(
            "{} already holds credentials (made for run {}); agents may be using them: remove the folder or pick \
             another one",
            dir.display(),
            load_manifest(dir).map_or_else(|_| "unknown".into(), |m| format!("{:?}", m.run))
        );
    }
    let mut hosts: Vec<String> = LOCAL_HOSTS.iter().map(|h| h.to_string()).collect();
    for host in &options.hosts {
        check_host(host)?;
        if !hosts.contains(host) {
            hosts.push(host.clone());
        }
    }
    let now = SystemTime::now().duration_since(UNIX_EPOCH).context("the system clock is before 1970")?;
    let expires = now + options.valid_for;
    let certificates = Certificates::new(run, uavs, &hosts, now.saturating_sub(CLOCK_SKEW), expires)?;

    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("creating the credentials folder {}", dir.display()))?;
    let mut rng = rand::rngs::OsRng;
    let mut dictionary = String::new();
    for (id, agent) in (0..uavs as UavId).zip(&certificates.agents) {
        let login = Login { user: username(id), password: Alphanumeric.sample_string(&mut rng, PASSWORD_LEN) };
        dictionary.push_str(&format!("{}:{}\n", login.user, login.password));
        let file = AgentFile { transport: TransportFile { auth: AuthFile { usrpwd: login } } };
        write_private(&agent_file(dir, id), &(serde_json::to_string_pretty(&file)? + "\n"))?;
        write_private(&agent_cert_file(dir, id), &agent.cert)?;
        write_private(&agent_key_file(dir, id), &agent.key)?;
    }
    write_private(&dir.join(DICTIONARY_FILE), &dictionary)?;
    write_private(&dir.join(CA_FILE), &certificates.ca)?;
    write_private(&dir.join(WORLD_CERT_FILE), &certificates.world.cert)?;
    write_private(&dir.join(WORLD_KEY_FILE), &certificates.world.key)?;
    let manifest = Manifest { run: run.as_str().to_owned(), uavs, hosts, expires: expires.as_secs() };
    write_private(&manifest_path, &(serde_json::to_string_pretty(&manifest)? + "\n"))?;
    Ok(manifest)
}

/// A certificate and its private key, PEM.
struct Certified {
    cert: String,
    key: String,
}

/// A run's authority (its certificate only) and the certificates it signed.
struct Certificates {
    ca: String,
    world: Certified,
    agents: Vec<Certified>,
}

impl Certificates {
    /// Certificates valid from `not_before` to `not_after` (since 1970): ECDSA P-256 keys,
    /// the world's for server authentication with `hosts` as its names, each agent's for
    /// client authentication with common name `agent<k>`.
    fn new(run: &RunId, uavs: usize, hosts: &[String], not_before: Duration, not_after: Duration) -> Result<Self> {
        let time = |d: Duration| {
            time::OffsetDateTime::from_unix_timestamp(d.as_secs() as i64).context("a certificate time out of range")
        };
        let (not_before, not_after) = (time(not_before)?, time(not_after)?);
        let params = |names: Vec<String>, common_name: String| -> Result<CertificateParams> {
            let mut p = CertificateParams::new(names).context("a certificate's host names")?;
            p.distinguished_name.push(DnType::CommonName, common_name);
            p.not_before = not_before;
            p.not_after = not_after;
            Ok(p)
        };
        let key = || KeyPair::generate().context("generating a key pair");

        let mut ca = params(Vec::new(), format!("swarm run {run} authority"))?;
        ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
        let ca = CertifiedIssuer::self_signed(ca, key()?).context("signing the run's authority")?;

        let leaf = |names: Vec<String>, common_name: String, usage: ExtendedKeyUsagePurpose| -> Result<Certified> {
            let mut p = params(names, common_name)?;
            p.is_ca = IsCa::ExplicitNoCa;
            p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            p.extended_key_usages = vec![usage];
            p.use_authority_key_identifier_extension = true;
            let key = key()?;
            let cert = p.signed_by(&key, &ca).context("signing a certificate")?;
            Ok(Certified { cert: cert.pem(), key: key.serialize_pem() })
        };
        let world = leaf(hosts.to_vec(), WORLD_COMMON_NAME.into(), ExtendedKeyUsagePurpose::ServerAuth)?;
        let agents = (0..uavs as UavId)
            .map(|id| leaf(Vec::new(), username(id), ExtendedKeyUsagePurpose::ClientAuth))
            .collect::<Result<_>>()?;
        Ok(Self { ca: ca.pem(), world, agents })
    }
}

/// Writes `text` to `path`, readable and writable by the owner only.
fn write_private(path: &Path, text: &str) -> Result<()> {
    let mut file = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("writing {}", path.display()))?;
    // `mode` applies only to a file this call creates.
    file.set_permissions(fs::Permissions::from_mode(0o600))
        .with_context(|| format!("restricting {} to its owner", path.display()))?;
    file.write_all(text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// Reads the folder's manifest.
pub fn load_manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join(MANIFEST_FILE);
    let text = fs::read_to_string(&path).with_context(|| {
        format!(
            "{} is not a secure run's credentials folder (no readable {MANIFEST_FILE}): make one with `launch \
             credentials <scenario> --run <run> --out {}`",
            dir.display(),
            dir.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "parsing {}: a folder made by an older build lacks the certificates; generate fresh credentials \
             (`launch credentials`)",
            path.display()
        )
    })
}

/// A credentials file that must be there, as an absolute path (zenoh reads certificates and
/// keys when the session opens, relative to wherever the process runs).
pub fn required_file(path: &Path, whose: &str) -> Result<PathBuf> {
    let absolute = fs::canonicalize(path).with_context(|| {
        format!("reading {whose} {}: copy it from the credentials folder the world was started with", path.display())
    })?;
    fs::File::open(&absolute).with_context(|| format!("reading {whose} {}", absolute.display()))?;
    Ok(absolute)
}

/// Reads agent `id`'s login from its credentials file in `dir`.
pub fn load_login(dir: &Path, id: UavId) -> Result<Login> {
    let path = agent_file(dir, id);
    let text = fs::read_to_string(&path).with_context(|| {
        format!(
            "reading agent {id}'s credentials {}: copy that file from the world's credentials folder",
            path.display()
        )
    })?;
    let file: AgentFile = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let login = file.transport.auth.usrpwd;
    ensure!(
        login.user == username(id),
        "{} holds the login of {:?}, not of {:?}: agent {id} needs its own file",
        path.display(),
        login.user,
        username(id)
    );
    Ok(login)
}

/// The `access_control` section of the world's zenoh configuration (zenoh 1.10 keys).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccessControl {
    pub enabled: bool,
    pub default_permission: &'static str,
    pub rules: Vec<Rule>,
    pub subjects: Vec<Subject>,
    pub policies: Vec<Policy>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rule {
    pub id: String,
    pub permission: &'static str,
    pub flows: Vec<&'static str>,
    pub messages: Vec<&'static str>,
    pub key_exprs: Vec<String>,
}

/// A subject matches a transport only when every one of its lists does: the login **and**
/// the common name of the client's certificate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Subject {
    pub id: String,
    pub usernames: Vec<String>,
    pub cert_common_names: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Policy {
    pub id: String,
    pub rules: Vec<String>,
    pub subjects: Vec<String>,
}

fn allow(id: String, flow: &'static str, message: &'static str, key: String) -> Rule {
    Rule { id, permission: "allow", flows: vec![flow], messages: vec![message], key_exprs: vec![key] }
}

/// The access control of `run` with agents `0..uavs` (the table in this module's header).
pub fn access_control(run: &RunId, uavs: usize) -> AccessControl {
    let mut rules = vec![
        allow("world-alive-sub".into(), "ingress", "declare_liveliness_subscriber", run.world_alive()),
        allow("world-alive".into(), "egress", "liveliness_token", run.world_alive()),
        allow("world-cmd-sub".into(), "egress", "declare_subscriber", run.cmd_all()),
        allow("world-join".into(), "egress", "declare_queryable", run.join_any()),
    ];
    let shared: Vec<String> = rules.iter().map(|r| r.id.clone()).collect();
    let mut subjects = Vec::with_capacity(uavs);
    let mut policies = Vec::with_capacity(uavs);
    for id in 0..uavs as UavId {
        let user = username(id);
        let own = [
            allow(format!("{user}-cmd"), "ingress", "put", run.cmd(id)),
            allow(format!("{user}-obs-sub"), "ingress", "declare_subscriber", run.obs(id)),
            allow(format!("{user}-join"), "ingress", "query", run.join_uav(id)),
            allow(format!("{user}-alive"), "ingress", "liveliness_token", run.uav_alive(id)),
            allow(format!("{user}-obs"), "egress", "put", run.obs(id)),
            allow(format!("{user}-welcome"), "egress", "reply", run.join_uav(id)),
        ];
        let mut policy_rules = shared.clone();
        policy_rules.extend(own.iter().map(|r| r.id.clone()));
        rules.extend(own);
        subjects.push(Subject {
            id: user.clone(),
            usernames: vec![user.clone()],
            cert_common_names: vec![user.clone()],
        });
        policies.push(Policy { id: user.clone(), rules: policy_rules, subjects: vec![user] });
    }
    AccessControl { enabled: true, default_permission: "deny", rules, subjects, policies }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_credentials_are_private_distinct_and_read_back() {
        let dir = tempdir();
        let run = RunId::new("r1").unwrap();
        let options = Options { hosts: vec!["world".into(), "10.1.2.3".into(), "localhost".into()], ..options() };
        let before = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs();
        let manifest = generate(&dir, &run, 3, Existing::Keep, &options).unwrap();
        assert_eq!((manifest.run.as_str(), manifest.uavs), ("r1", 3));
        assert_eq!(manifest.hosts, ["localhost", "127.0.0.1", "::1", "world", "10.1.2.3"], "local names first, once");
        let valid = manifest.expires - before;
        assert!((86_400..86_410).contains(&valid), "valid for the day asked: {valid} s");
        assert_eq!(load_manifest(&dir).unwrap(), manifest);
        let mut files: Vec<String> =
            fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        files.sort();
        let mut expected: Vec<String> = ["access.json", "ca.crt", "dictionary.txt", "world.crt", "world.key"]
            .into_iter()
            .map(String::from)
            .chain((0..3).flat_map(|k| ["crt", "json5", "key"].map(|e| format!("agent-{k}.{e}"))))
            .collect();
        expected.sort();
        assert_eq!(files, expected, "no authority key is written");
        for k in 0..3 {
            let cert = fs::read_to_string(agent_cert_file(&dir, k)).unwrap();
            let key = fs::read_to_string(agent_key_file(&dir, k)).unwrap();
            assert!(cert.starts_with("-----BEGIN CERTIFICATE-----"), "{cert}");
            assert!(key.starts_with("-----BEGIN PRIVATE KEY-----"), "{key}");
        }
        let logins: Vec<Login> = (0..3).map(|id| load_login(&dir, id).unwrap()).collect();
        assert_eq!(logins[2].user, "agent2");
        assert!(logins.iter().all(|l| l.password.len() == PASSWORD_LEN));
        assert_ne!(logins[0].password, logins[1].password);
        let dictionary = fs::read_to_string(dir.join(DICTIONARY_FILE)).unwrap();
        assert_eq!(dictionary.lines().nth(1).unwrap(), format!("agent1:{}", logins[1].password));
        for entry in fs::read_dir(&dir).unwrap() {
            let mode = entry.unwrap().metadata().unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600);
        }
        assert_eq!(fs::metadata(&dir).unwrap().permissions().mode() & 0o777, 0o700);

        let ca = fs::read(dir.join(CA_FILE)).unwrap();
        let err = generate(&dir, &run, 3, Existing::Keep, &options).unwrap_err().to_string();
        assert!(err.contains("already holds credentials"), "{err}");
        assert_eq!(load_login(&dir, 1).unwrap(), logins[1], "a refused generate leaves the old files intact");
        assert_eq!(fs::read(dir.join(CA_FILE)).unwrap(), ca);
        generate(&dir, &run, 3, Existing::Replace, &options).unwrap();
        assert_ne!(load_login(&dir, 1).unwrap(), logins[1], "replaced with fresh passwords");
        assert_ne!(fs::read(dir.join(CA_FILE)).unwrap(), ca, "and a fresh authority");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn credentials_of_another_run_fleet_or_uav_are_refused_with_the_fix() {
        let dir = tempdir();
        let manifest = generate(&dir, &RunId::new("a").unwrap(), 2, Existing::Keep, &options()).unwrap();
        let err = manifest.check(&dir, &RunId::new("b").unwrap(), 2).unwrap_err().to_string();
        assert!(err.contains("made for run \"a\"") && err.contains("--run a"), "{err}");
        let err = manifest.check(&dir, &RunId::new("a").unwrap(), 3).unwrap_err().to_string();
        assert!(err.contains("for 2 UAVs"), "{err}");
        fs::copy(agent_file(&dir, 0), agent_file(&dir, 1)).unwrap();
        let err = load_login(&dir, 1).unwrap_err().to_string();
        assert!(err.contains("\"agent0\", not of \"agent1\""), "{err}");
        let err = format!("{:#}", load_login(&dir, 5).unwrap_err());
        assert!(err.contains("agent-5.json5"), "{err}");
        let err = format!("{:#}", load_manifest(&dir.join("missing")).unwrap_err());
        assert!(err.contains("launch credentials"), "{err}");
        let expired = UNIX_EPOCH + Duration::from_secs(manifest.expires + 3 * 86_400);
        let err = manifest.check_expiry(&dir, expired).unwrap_err().to_string();
        assert!(err.contains("expired 3 days ago") && err.contains("--valid-days"), "{err}");
        manifest.check_expiry(&dir, UNIX_EPOCH + Duration::from_secs(manifest.expires - 1)).unwrap();
        let err = format!("{:#}", required_file(&agent_cert_file(&dir, 7), "agent 7's certificate").unwrap_err());
        assert!(err.contains("agent-7.crt") && err.contains("copy it from the credentials folder"), "{err}");
        // A folder of an older build, without certificates, is refused with the fix.
        fs::write(dir.join(MANIFEST_FILE), r#"{"run": "a", "uavs": 2}"#).unwrap();
        let err = format!("{:#}", load_manifest(&dir).unwrap_err());
        assert!(err.contains("generate fresh credentials") && err.contains("hosts"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn host_names_a_certificate_cannot_carry_are_refused_before_anything_is_written() {
        for good in ["world", "agent-host.example.org", "10.0.0.5", "fe80::1", "a1"] {
            check_host(good).unwrap();
        }
        for bad in ["", "tls/world:7447", "world:7447", "-x", "a..b", "a_b", "wörld"] {
            let err = check_host(bad).unwrap_err().to_string();
            assert!(err.contains("neither an IP address nor a DNS name"), "{bad}: {err}");
        }
        let dir = tempdir();
        let options = Options { hosts: vec!["world:7447".into()], ..options() };
        assert!(generate(&dir, &RunId::new("h").unwrap(), 1, Existing::Keep, &options).is_err());
        assert!(!dir.exists(), "nothing written");
    }

    #[test]
    fn each_agent_may_use_only_its_own_keys() {
        let run = RunId::new("r").unwrap();
        let acl = access_control(&run, 2);
        assert_eq!(acl.default_permission, "deny");
        let allowed = |user: &str, flow: &str, message: &str| -> Vec<String> {
            let policy = acl.policies.iter().find(|p| p.subjects == [user.to_owned()]).unwrap();
            acl.rules
                .iter()
                .filter(|r| policy.rules.contains(&r.id) && r.flows == [flow] && r.messages == [message])
                .flat_map(|r| r.key_exprs.clone())
                .collect()
        };
        assert_eq!(allowed("agent1", "ingress", "put"), ["swarm/r/uav/1/cmd"]);
        assert_eq!(allowed("agent1", "ingress", "declare_subscriber"), ["swarm/r/uav/1/obs"]);
        assert_eq!(allowed("agent1", "ingress", "query"), ["swarm/r/join/1"]);
        assert_eq!(allowed("agent1", "ingress", "liveliness_token"), ["swarm/r/uav/1/alive"]);
        assert_eq!(allowed("agent1", "egress", "put"), ["swarm/r/uav/1/obs"]);
        assert_eq!(allowed("agent0", "egress", "put"), ["swarm/r/uav/0/obs"]);
        assert!(allowed("agent0", "ingress", "declare_queryable").is_empty());
        assert!(allowed("agent0", "ingress", "delete").is_empty());
        let subject = acl.subjects.iter().find(|s| s.id == "agent1").unwrap();
        assert_eq!(
            (&subject.usernames[..], &subject.cert_common_names[..]),
            (&["agent1".to_owned()][..], &["agent1".to_owned()][..])
        );
        let ids: std::collections::BTreeSet<&String> = acl.rules.iter().map(|r| &r.id).collect();
        assert_eq!(ids.len(), acl.rules.len(), "rule ids are unique");
    }

    fn options() -> Options {
        Options::local(Duration::from_secs(86_400))
    }

    fn tempdir() -> PathBuf {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("swarm-secure-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }
}
