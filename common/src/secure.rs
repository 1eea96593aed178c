//! Secure mode: per-run credentials, and the access control that binds each agent's login
//! to its own UAV's keys.
//!
//! A secure run's folder (`launch credentials`, or `<out>/secure/` of `launch run --secure`):
//!
//! ```text
//! access.json        the run id and UAV count the credentials were made for
//! dictionary.txt     agent<k>:<password>, one line per UAV: the world checks logins against it
//! agent-<k>.json5    agent k's login, a zenoh configuration fragment (transport/auth/usrpwd)
//! ```
//!
//! Every file is readable by its owner only (mode 0600). The world, which is the zenoh
//! router, accepts only sessions that log in as one of the dictionary's users, and its
//! access control (default deny, enforced per transport at the router) lets user `agent<k>`:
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

use anyhow::{bail, ensure, Context, Result};
use rand::distributions::{Alphanumeric, DistString};
use serde::{Deserialize, Serialize};

use crate::intent::UavId;
use crate::protocol::keys::RunId;

/// The manifest of a secure run's folder.
pub const MANIFEST_FILE: &str = "access.json";
/// The user/password dictionary the world checks logins against.
pub const DICTIONARY_FILE: &str = "dictionary.txt";
/// Characters of every generated password (alphanumeric: about 190 bits).
pub const PASSWORD_LEN: usize = 32;

/// What a secure run's folder was made for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The run id every key of the access control is namespaced with.
    pub run: String,
    /// UAVs 0..uavs, one login each.
    pub uavs: usize,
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
        Ok(())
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

/// Whether [`generate`] may replace credentials already in the folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse: agents elsewhere may hold the old ones.
    Keep,
    /// Replace them (a `launch run --secure` makes fresh ones for every run).
    Replace,
}

/// Writes fresh random credentials for UAVs `0..uavs` of `run` into `dir` (created with
/// mode 0700; every file 0600).
pub fn generate(dir: &Path, run: &RunId, uavs: usize, existing: Existing) -> Result<Manifest> {
    let manifest_path = dir.join(MANIFEST_FILE);
    if existing == Existing::Keep && manifest_path.exists() {
        bail!(
            "{} already holds credentials (made for run {}); agents may be using them: remove the folder or pick \
             another one",
            dir.display(),
            load_manifest(dir).map_or_else(|_| "unknown".into(), |m| format!("{:?}", m.run))
        );
    }
    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("creating the credentials folder {}", dir.display()))?;
    let mut rng = rand::rngs::OsRng;
    let mut dictionary = String::new();
    for id in 0..uavs as UavId {
        let login = Login { user: username(id), password: Alphanumeric.sample_string(&mut rng, PASSWORD_LEN) };
        dictionary.push_str(&format!("{}:{}\n", login.user, login.password));
        let file = AgentFile { transport: TransportFile { auth: AuthFile { usrpwd: login } } };
        write_private(&agent_file(dir, id), &(serde_json::to_string_pretty(&file)? + "\n"))?;
    }
    write_private(&dir.join(DICTIONARY_FILE), &dictionary)?;
    let manifest = Manifest { run: run.as_str().to_owned(), uavs };
    write_private(&manifest_path, &(serde_json::to_string_pretty(&manifest)? + "\n"))?;
    Ok(manifest)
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
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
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

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Subject {
    pub id: String,
    pub usernames: Vec<String>,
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
        subjects.push(Subject { id: user.clone(), usernames: vec![user.clone()] });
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
        let manifest = generate(&dir, &run, 3, Existing::Keep).unwrap();
        assert_eq!(manifest, Manifest { run: "r1".into(), uavs: 3 });
        assert_eq!(load_manifest(&dir).unwrap(), manifest);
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

        let err = generate(&dir, &run, 3, Existing::Keep).unwrap_err().to_string();
        assert!(err.contains("already holds credentials"), "{err}");
        assert_eq!(load_login(&dir, 1).unwrap(), logins[1], "a refused generate leaves the old files intact");
        generate(&dir, &run, 3, Existing::Replace).unwrap();
        assert_ne!(load_login(&dir, 1).unwrap(), logins[1], "replaced with fresh passwords");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn credentials_of_another_run_fleet_or_uav_are_refused_with_the_fix() {
        let dir = tempdir();
        let manifest = generate(&dir, &RunId::new("a").unwrap(), 2, Existing::Keep).unwrap();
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
        fs::remove_dir_all(&dir).unwrap();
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
        let ids: std::collections::BTreeSet<&String> = acl.rules.iter().map(|r| &r.id).collect();
        assert_eq!(ids.len(), acl.rules.len(), "rule ids are unique");
    }

    fn tempdir() -> PathBuf {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("swarm-secure-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }
}
