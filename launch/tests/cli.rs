//! `launch run` and `launch batch` refuse bad input before they start any process, with a
//! message that names the problem, and leave existing files alone.

use std::process::Command;

use swarm_common::run_folder::SUMMARY_FILE;

fn launch(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_launch")).args(args).output().expect("run launch")
}

#[test]
fn a_missing_scenario_file_is_named() {
    let out = launch(&["run", "/nonexistent/paper.toml", "--out", "/tmp/never-created-by-launch"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/paper.toml"), "{err}");
    assert!(!std::path::Path::new("/tmp/never-created-by-launch").exists());
}

#[test]
fn an_invalid_scenario_names_the_key_and_leaves_the_output_folder_intact() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.toml");
    std::fs::write(&scenario, "[room]\nsize = [4, 4, 4]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [9, 0, 0]\n").unwrap();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    std::fs::write(out_dir.join(SUMMARY_FILE), "previous").unwrap();
    let out = launch(&["run", scenario.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("uav[0].goal"), "{err}");
    assert_eq!(std::fs::read_to_string(out_dir.join(SUMMARY_FILE)).unwrap(), "previous");
}

#[test]
fn an_unknown_key_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("typo.toml");
    std::fs::write(&scenario, "[room]\nsize = [4, 4, 4]\n[sim]\ndtt = 0.001\n[random]\nuavs = 1\n").unwrap();
    let out = launch(&["run", scenario.to_str().unwrap(), "--out", dir.path().join("o").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("dtt"));
}

#[test]
fn an_unwritable_output_folder_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let paper = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml");
    let out = launch(&["run", paper, "--out", file.join("sub").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("output folder"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_flag_of_the_other_engine_is_named_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml");
    let out_dir = dir.path().join("out");
    let cases: [(&[&str], &[&str]); 3] = [
        (&["--engine", "inproc", "--realtime", "--lease", "1"], &["--realtime, --lease", "--engine bus"]),
        (&["--engine", "inproc", "--secure"], &["--secure only apply", "drop it"]),
        (&["--no-trajectory"], &["--no-trajectory only applies to `--engine inproc`"]),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["run", scenario, "--out", out_dir.to_str().unwrap()];
        args.extend(flags);
        let out = launch(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        for e in expected {
            assert!(err.contains(e), "{flags:?}: expected `{e}` in: {err}");
        }
        assert!(!out_dir.exists(), "{flags:?} created the output folder");
    }
}

/// `--policy` and `--temporary-goal` words are checked before anything is written: an unknown
/// word is refused naming the flag and the words it takes, and so is a word listed twice or a
/// temporary goal with no paper policy to apply it to.
#[test]
fn bad_batch_policies_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("batch");
    let out = out_dir.to_str().unwrap();
    let pibt_base = dir.path().join("pibt.toml");
    std::fs::write(&pibt_base, "[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n[policy]\nkind = \"pibt\"\n").unwrap();
    let room = ["--room", "5,5,2", "--uavs", "1", "--seeds", "0..2"];
    let cases: [(&[&str], &[&str]); 7] = [
        (&["--policy", "greedy"], &["--policy", "greedy", "`paper`", "`pibt`"]),
        (&["--policy", "paper,Pibt"], &["--policy", "Pibt", "`paper`", "`pibt`"]),
        (&["--temporary-goal", "sideways"], &["--temporary-goal", "sideways", "`goal`", "`position`"]),
        (&["--policy", "paper,pibt,paper"], &["--policy lists paper twice"]),
        (&["--temporary-goal", "goal,goal"], &["--temporary-goal lists goal twice"]),
        (
            &["--policy", "pibt", "--temporary-goal", "position"],
            &["--temporary-goal applies only to the paper policy", "(--policy)"],
        ),
        (&["--base", pibt_base.to_str().unwrap(), "--temporary-goal", "goal"], &["the base file's [policy] kind"]),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["batch", "--out", out];
        // A --base replaces the generated room.
        if !flags.contains(&"--base") {
            args.extend(&room[..2]);
        }
        args.extend(&room[2..]);
        args.extend(flags);
        let o = launch(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {err}");
        for e in expected {
            assert!(err.contains(e), "{flags:?}: expected `{e}` in: {err}");
        }
        assert!(!out_dir.exists(), "{flags:?} created the output folder");
    }
}

/// `--motion` takes `stop` or `continuous` (for `launch batch`, a list of them, each once), and
/// anything else is refused naming both before anything is written; so is a motion the scenario
/// cannot fly.
#[test]
fn bad_motions_are_refused_naming_the_two_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let out = out_dir.to_str().unwrap();
    let crossing = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml");
    // A sensing range long enough for stop motion (2.1 m) but not for continuous motion (2.17 m).
    let short_sight = dir.path().join("short-sight.toml");
    std::fs::write(&short_sight, "[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n[sensing]\nrange = 2.15\n").unwrap();
    let short_sight = short_sight.to_str().unwrap();
    let both = ["invalid value", "[possible values: stop, continuous]"];
    let cases: [(&[&str], &[&str]); 6] = [
        (&["run", crossing, "--motion", "smooth"], &both),
        (&["run", crossing, "--motion", "smooth", "--engine", "inproc"], &both),
        (&["run", short_sight, "--motion", "continuous"], &["--motion continuous", "sensing.range"]),
        (&["batch", "--room", "5,5,2", "--uavs", "1", "--seeds", "0..2", "--motion", "stop,Smooth"], &both),
        (
            &["batch", "--room", "5,5,2", "--uavs", "1", "--seeds", "0", "--motion", "stop,stop"],
            &["--motion lists stop twice"],
        ),
        (
            &["batch", "--base", short_sight, "--uavs", "1", "--seeds", "0", "--motion", "continuous"],
            &["sensing.range"],
        ),
    ];
    for (args, expected) in cases {
        let o = launch(&[args, &["--out", out]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for e in expected {
            assert!(err.contains(e), "{args:?}: expected `{e}` in: {err}");
        }
        assert!(!out_dir.exists(), "{args:?} created the output folder");
    }
}
