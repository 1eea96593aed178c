//! The coordination and controller scenarios of `scenarios/`, each end to end over the bus.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use swarm_common::run_folder::TrajectoryRow;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use swarm_tests::{launch, scenario, summary, trajectory};

fn run(name: &str, out: &Path) -> Result<Summary> {
    let file = scenario(name);
    let o =
        launch(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], Duration::from_secs(120))?;
    let s = summary(out)?;
    assert!(o.status.success(), "{name}: {} ({})", s.status, s.reason);
    assert_eq!(s.status, Status::Success);
    assert!(s.collisions.is_empty(), "{name}: {:?}", s.collisions);
    Ok(s)
}

#[test]
fn the_paper_stalemate_is_resolved_by_the_temporary_goal() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let s = run("goal_swap.toml", dir.path())?;
    assert!(s.uavs.iter().all(|u| u.reached));
    ends_where_the_summary_says("goal_swap.toml", &s, &trajectory(dir.path())?)?;
    assert!(s.uavs.iter().any(|u| u.temporary_goals >= 1), "{:?}", s.uavs);
    assert!(s.uavs.iter().any(|u| u.waits > 2), "someone waited more than max_wait turns");
    Ok(())
}

#[test]
fn crossing_paths_and_a_narrow_gap_are_flown_without_a_conflict() -> Result<()> {
    let dir = tempfile::tempdir()?;
    for name in ["crossing.toml", "narrow_gap.toml"] {
        let out = dir.path().join(name);
        let s = run(name, &out)?;
        assert!(s.uavs.iter().all(|u| u.reached), "{name}");
        assert!(s.uavs.iter().map(|u| u.waits).sum::<u32>() >= 1, "{name}: the paths conflict, someone must wait");
        // Cells are 1 m: two UAVs in neighbouring cells are at least ~1 m apart.
        let rows = trajectory(&out)?;
        assert!(s.min_separation_m.unwrap() > 0.9, "{name}: {:?}", s.min_separation_m);
        assert_eq!(rows.len() as u64, (s.ticks + 1) * s.uavs.len() as u64, "a row per tick and one at the end");
        ends_where_the_summary_says(name, &s, &rows)?;
    }
    Ok(())
}

fn ends_where_the_summary_says(name: &str, s: &Summary, rows: &[TrajectoryRow]) -> Result<()> {
    swarm_tests::ends_where_the_summary_says(s, &Scenario::load(&scenario(name))?, rows)
}

#[test]
fn lee_2010_recovery_from_upside_down_from_a_scenario_file() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let s = run("lee_recovery.toml", dir.path())?;
    assert!(s.uavs[0].reversed_ticks > 0, "upside down, the rotors push backwards");
    assert_eq!(s.uavs[0].saturated_ticks, 0, "reversible rotors without a limit never saturate");
    let rows = trajectory(dir.path())?;
    let first = rows.first().unwrap();
    let r33 = first.state.r[(2, 2)];
    assert!(r33 < -0.99, "starts upside down: r33 = {r33}");
    // Ψ = ½ tr(I − Rcᵀ R) with Rc = I at hover (b1d = e1): ½ (3 − tr R).
    let psi = |r: &nalgebra::Matrix3<f64>| 0.5 * (3.0 - r[(0, 0)] - r[(1, 1)] - r[(2, 2)]);
    let recovered = rows.iter().find(|r| psi(&r.state.r) < 0.01).expect("the attitude recovers");
    assert!(recovered.time < 5.0, "Ψ < 0.01 after {} s", recovered.time);
    assert!(s.uavs[0].arrival_time_s.unwrap() < 10.0, "back at x_d within 10 s");
    ends_where_the_summary_says("lee_recovery.toml", &s, &rows)?;
    eprintln!(
        "Lee (ii) over the bus: Ψ < 0.01 at {:.2} s, arrived (hover within 5 cm) at {:.2} s, {} ticks with a \
         reversed rotor",
        recovered.time, s.sim_time_s, s.uavs[0].reversed_ticks
    );
    Ok(())
}
