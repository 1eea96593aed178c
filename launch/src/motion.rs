//! `--motion stop|continuous`: how the UAVs of a run fly between cells, over the scenario file's
//! `[motion] kind` (docs/files.md §1.3), for `launch run` and, as a list, `launch batch`.
//!
//! `launch run --motion` does not change the file it was given. When the file already says that
//! kind it is flown as it is; otherwise launch writes the scenario it flies into the run folder's
//! `scenario.toml` (the file with that one value changed, and a first line saying so) and hands
//! that copy to the world or the in-process engine. So the run folder says which motion was flown,
//! and `launch run <out>/scenario.toml` replays it without the flag.

use std::path::Path;

use anyhow::{Context, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use swarm_common::params::MotionKind;
use swarm_common::scenario::Scenario;

/// Every motion kind, in the order `--help` lists them.
pub const MOTIONS: [MotionKind; 2] = [MotionKind::Stop, MotionKind::Continuous];

/// The parser of one `--motion` word: clap refuses any other word, listing the ones there are.
pub fn parser() -> impl TypedValueParser<Value = MotionKind> {
    PossibleValuesParser::new(MOTIONS.map(MotionKind::as_str))
        .map(|word| word.parse::<MotionKind>().expect("every listed motion parses"))
}

/// The scenario a run flies when `--motion` asks for a kind its file does not say.
pub struct Overridden {
    /// The file's text with `[motion] kind` set, for the run folder's `scenario.toml`.
    pub text: String,
    /// That text, parsed and validated.
    pub scenario: Scenario,
}

/// What `launch run --motion <asked>` flies instead of `file`, read from `path`: `None` when the
/// flag is not given or the file already says that kind.
pub fn overridden(path: &Path, file: &Scenario, asked: Option<MotionKind>) -> Result<Option<Overridden>> {
    let Some(kind) = asked.filter(|&kind| kind != file.motion.kind) else { return Ok(None) };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading scenario {}", path.display()))?;
    let header = format!(
        "# launch run --motion {}: [motion] kind is \"{}\" here, \"{}\" in {}\n",
        kind.as_str(),
        kind.as_str(),
        file.motion.kind.as_str(),
        path.display()
    );
    let text = header + &with_kind(&text, kind).with_context(|| format!("--motion: editing {}", path.display()))?;
    let scenario = Scenario::from_toml_str(&text).with_context(|| {
        format!("--motion {}: {} with [motion] kind = \"{}\"", kind.as_str(), path.display(), kind.as_str())
    })?;
    Ok(Some(Overridden { text, scenario }))
}

/// `text`, a scenario file, with `[motion] kind` set to `kind`: everything else as written (its
/// comments, layout and other `[motion]` keys), and a `[motion]` table added at the end when the
/// file has none.
pub fn with_kind(text: &str, kind: MotionKind) -> Result<String> {
    let mut doc: toml_edit::DocumentMut = text.parse().context("not a TOML file")?;
    let word = kind.as_str();
    match doc.get_mut("motion").and_then(toml_edit::Item::as_table_like_mut) {
        Some(motion) => match motion.get_mut("kind").and_then(toml_edit::Item::as_value_mut) {
            // The value's surroundings (spacing, a comment after it) stay.
            Some(old) => {
                let decor = old.decor().clone();
                *old = word.into();
                *old.decor_mut() = decor;
            }
            None => {
                motion.insert("kind", toml_edit::value(word));
            }
        },
        None => {
            let mut motion = toml_edit::Table::new();
            motion.insert("kind", toml_edit::value(word));
            doc.insert("motion", toml_edit::Item::Table(motion));
        }
    }
    Ok(doc.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_motion_is_listed_and_parses_from_its_word() {
        // No `_` arm: a new kind does not compile here until it is in MOTIONS.
        let listed = |kind: MotionKind| match kind {
            MotionKind::Stop | MotionKind::Continuous => MOTIONS.contains(&kind),
        };
        for kind in MOTIONS {
            assert!(listed(kind));
            assert_eq!(kind.as_str().parse::<MotionKind>(), Ok(kind));
        }
    }

    fn kind_of(text: &str) -> MotionKind {
        let table: toml::Table = toml::from_str(text).unwrap();
        table["motion"]["kind"].as_str().unwrap().parse().unwrap()
    }

    #[test]
    fn the_kind_is_changed_and_nothing_else() {
        let text = "# my room\nname = \"r\"\n\n[motion]\nkind = \"stop\"  # the paper's\nlookahead = 2\n\n[sim]\nmax_time = 9.0\n";
        let edited = with_kind(text, MotionKind::Continuous).unwrap();
        assert_eq!(edited, text.replace("\"stop\"", "\"continuous\""));
        let back = with_kind(&edited, MotionKind::Stop).unwrap();
        assert_eq!(back, text, "and back, byte for byte");

        let without_kind = "[motion]\nlookahead = 2\n[sim]\nmax_time = 9.0\n";
        let edited = with_kind(without_kind, MotionKind::Continuous).unwrap();
        assert_eq!(edited, "[motion]\nlookahead = 2\nkind = \"continuous\"\n[sim]\nmax_time = 9.0\n");

        let without_table = "# my room\nname = \"r\"\n[sim]\nmax_time = 9.0\n";
        let edited = with_kind(without_table, MotionKind::Continuous).unwrap();
        assert_eq!(edited, format!("{without_table}\n[motion]\nkind = \"continuous\"\n"));

        for inline in ["motion = { kind = \"stop\", lookahead = 2 }\n", "motion.kind = \"stop\"\n"] {
            let edited = with_kind(inline, MotionKind::Continuous).unwrap();
            assert_eq!(edited, inline.replace("\"stop\"", "\"continuous\""));
            assert_eq!(kind_of(&edited), MotionKind::Continuous);
        }
        assert!(with_kind("[motion\n", MotionKind::Stop).is_err());
    }

    #[test]
    fn a_run_flies_the_file_unless_the_flag_asks_for_another_kind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        let text = "# two UAVs\n[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n";
        std::fs::write(&path, text).unwrap();
        let file = Scenario::load(&path).unwrap();
        assert_eq!(file.motion.kind, MotionKind::Stop, "no [motion]: stop");
        assert!(overridden(&path, &file, None).unwrap().is_none());
        assert!(overridden(&path, &file, Some(MotionKind::Stop)).unwrap().is_none(), "the file says stop already");

        let flown = overridden(&path, &file, Some(MotionKind::Continuous)).unwrap().expect("another kind");
        assert_eq!(flown.scenario.motion.kind, MotionKind::Continuous);
        assert_eq!(flown.scenario.uavs, file.uavs, "the same scenario otherwise");
        let first = flown.text.lines().next().unwrap();
        assert!(
            first.starts_with("# launch run --motion continuous: [motion] kind is \"continuous\" here, \"stop\" in ")
                && first.ends_with("s.toml"),
            "{first}"
        );
        assert!(flown.text.contains(text), "the file's own lines are kept: {}", flown.text);
        assert_eq!(Scenario::from_toml_str(&flown.text).unwrap().motion.kind, MotionKind::Continuous);
    }
}
