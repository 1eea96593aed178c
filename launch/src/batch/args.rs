//! The command-line values of `launch batch`, each parsed and checked on its own so that a bad
//! one is refused by clap with the flag's name before anything is read or written.

use std::fmt;

use swarm_common::params::{PolicyKind, TemporaryGoal};
use swarm_common::scenario::{MAX_AXIS_CELLS, MAX_ROOM_CELLS};

/// A half-open range of seeds `start..end`, never empty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedRange {
    pub start: u64,
    pub end: u64,
}

impl SeedRange {
    pub fn len(&self) -> u64 {
        self.end - self.start
    }

    pub fn iter(&self) -> impl Iterator<Item = u64> {
        self.start..self.end
    }
}

impl fmt::Display for SeedRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

/// TOML integers are signed 64-bit: a seed above this cannot be written into a scenario file.
const MAX_SEED: u64 = i64::MAX as u64;

/// `A..B` (B excluded, as in Rust), `A..=B` (B included) or a single seed `N`.
pub fn parse_seeds(text: &str) -> Result<SeedRange, String> {
    let number = |s: &str| -> Result<u64, String> {
        let n: u64 = s.trim().parse().map_err(|_| format!("`{s}` is not a seed (a whole number ≥ 0)"))?;
        if n > MAX_SEED {
            return Err(format!("seed {n} is above {MAX_SEED}, the largest a scenario file can hold"));
        }
        Ok(n)
    };
    let (start, end) = if let Some((a, b)) = text.split_once("..=") {
        let (a, b) = (number(a)?, number(b)?);
        if b < a {
            return Err(format!("{text} is reversed: the first seed must not exceed the last"));
        }
        (a, b + 1)
    } else if let Some((a, b)) = text.split_once("..") {
        let (a, b) = (number(a)?, number(b)?);
        if b < a {
            return Err(format!("{text} is reversed: the start must be below the end"));
        }
        if a == b {
            return Err(format!("{text} is empty: the end is excluded, so {a}..{} runs seed {a}", a + 1));
        }
        (a, b)
    } else {
        let n = number(text)?;
        (n, n + 1)
    };
    Ok(SeedRange { start, end })
}

/// One UAV count of `--uavs`: at least 1.
pub fn parse_uav_count(text: &str) -> Result<u32, String> {
    let n: u32 = text.trim().parse().map_err(|_| format!("`{text}` is not a UAV count (a whole number ≥ 1)"))?;
    if n == 0 {
        return Err("0 UAVs: every run needs at least 1".into());
    }
    Ok(n)
}

/// `X,Y,Z` cells, each at least 1 and within the scenario file's room limits.
pub fn parse_room(text: &str) -> Result<[u32; 3], String> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("`{text}` is not a room size: give cells along x, y and z, e.g. 12,12,12"));
    }
    let mut size = [0u32; 3];
    for (axis, part) in parts.iter().enumerate() {
        let n: u32 = part.trim().parse().map_err(|_| format!("`{part}` is not a number of cells"))?;
        if n == 0 || n > MAX_AXIS_CELLS {
            return Err(format!("{n} cells along {} is outside 1..={MAX_AXIS_CELLS}", ["x", "y", "z"][axis]));
        }
        size[axis] = n;
    }
    let total: u64 = size.iter().map(|&n| n as u64).product();
    if total > MAX_ROOM_CELLS {
        return Err(format!("{text} is {total} cells, more than the limit of {MAX_ROOM_CELLS}"));
    }
    Ok(size)
}

/// The fraction of the room's cells drawn as obstacles, in [0, 1).
pub fn parse_density(text: &str) -> Result<f64, String> {
    let d: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if !(0.0..1.0).contains(&d) {
        return Err(format!("{d} is outside [0, 1): it is the fraction of cells that are obstacles"));
    }
    Ok(d)
}

/// One `[policy] kind` of `--policy`, by its name in the scenario file. Unknown names are
/// refused with serde's list of the kinds `PolicyKind` has, so the message stays right when a
/// kind is added.
pub fn parse_policy(text: &str) -> Result<PolicyKind, String> {
    word(text)
}

/// One `[policy] temporary_goal` reading of `--temporary-goal` (`goal`, `position`), refused
/// like [`parse_policy`] when unknown.
pub fn parse_temporary_goal(text: &str) -> Result<TemporaryGoal, String> {
    word(text)
}

/// A word of the scenario file's enum `T`, read the way the scenario file reads it.
fn word<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    toml::Value::String(text.trim().to_owned()).try_into::<T>().map_err(|e| e.message().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges() {
        assert_eq!(parse_seeds("0..100"), Ok(SeedRange { start: 0, end: 100 }));
        assert_eq!(parse_seeds("3..=5"), Ok(SeedRange { start: 3, end: 6 }));
        assert_eq!(parse_seeds("9"), Ok(SeedRange { start: 9, end: 10 }));
        assert!(parse_seeds("5..5").unwrap_err().contains("empty"));
        assert!(parse_seeds("10..5").unwrap_err().contains("reversed"));
        assert!(parse_seeds("6..=5").unwrap_err().contains("reversed"));
        assert!(parse_seeds("a..5").unwrap_err().contains("not a seed"));
        assert!(parse_seeds("-1..5").is_err());
        assert!(parse_seeds(&format!("0..{}", u64::MAX)).unwrap_err().contains("largest"));
    }

    #[test]
    fn counts_rooms_and_densities() {
        assert_eq!(parse_uav_count("5"), Ok(5));
        assert!(parse_uav_count("0").unwrap_err().contains("at least 1"));
        assert_eq!(parse_room("12,12,4"), Ok([12, 12, 4]));
        assert!(parse_room("12,12").is_err());
        assert!(parse_room("0,4,4").is_err());
        assert!(parse_room("4096,4096,2").unwrap_err().contains("limit"));
        assert_eq!(parse_density("0"), Ok(0.0));
        assert!(parse_density("1").is_err());
        assert!(parse_density("-0.1").is_err());
        assert!(parse_density("NaN").is_err());
    }

    #[test]
    fn policies_are_the_kinds_that_exist() {
        assert_eq!(parse_policy("paper"), Ok(PolicyKind::Paper));
        assert_eq!(parse_policy("pibt"), Ok(PolicyKind::Pibt));
        let e = parse_policy("greedy").unwrap_err();
        assert!(e.contains("greedy") && e.contains("`paper`") && e.contains("`pibt`"), "{e}");
        assert_eq!(parse_temporary_goal("position"), Ok(TemporaryGoal::Position));
        assert_eq!(parse_temporary_goal(" goal"), Ok(TemporaryGoal::Goal));
        let e = parse_temporary_goal("sideways").unwrap_err();
        assert!(e.contains("sideways") && e.contains("`goal`") && e.contains("`position`"), "{e}");
    }
}
