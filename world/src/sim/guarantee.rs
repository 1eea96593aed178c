//! Whether the run's policy promises anything for its scenario (`summary.json` `policy`,
//! docs/coordination.md §10): PIBT's guarantee needs a biconnected free-cell graph and fewer
//! UAVs than free cells. The paper's rules and `pibt_swap` promise nothing.

use swarm_common::graph::{biconnectivity, Biconnectivity};
use swarm_common::params::PolicyKind;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Guarantee, PolicyReport};

use super::books::cell_text;

/// What `summary.json` says of the scenario's policy.
pub fn report(scenario: &Scenario) -> PolicyReport {
    let kind = scenario.policy.kind;
    match kind {
        PolicyKind::Paper => {
            PolicyReport { kind, temporary_goal: Some(scenario.policy.temporary_goal), guarantee: None }
        }
        PolicyKind::Pibt => PolicyReport { kind, temporary_goal: None, guarantee: Some(pibt(scenario)) },
        // A retreat moves even the highest-ranked UAV away from its goal, which PIBT's argument
        // does not allow for: nothing is proven (docs/coordination.md §13).
        PolicyKind::PibtSwap | PolicyKind::PibtMakeWay | PolicyKind::PibtGroup => {
            PolicyReport { kind, temporary_goal: None, guarantee: None }
        }
    }
}

fn pibt(scenario: &Scenario) -> Guarantee {
    let free = scenario.obstacles.free_count();
    let uavs = scenario.uavs.len();
    let (graph_ok, graph) = match biconnectivity(&scenario.obstacles) {
        Biconnectivity::Biconnected => (true, "the free cells are biconnected".to_owned()),
        Biconnectivity::Disconnected => (false, "the free cells are not connected".to_owned()),
        Biconnectivity::TooSmall => (false, "fewer than three free cells".to_owned()),
        Biconnectivity::CutCells { cells, count } => {
            let shown: Vec<String> = cells.iter().map(|&c| cell_text(c)).collect();
            let more = if count > cells.len() { format!(" and {} more", count - cells.len()) } else { String::new() };
            (false, format!("the free cells are not biconnected: {count} cut cells ({}{more})", shown.join(", ")))
        }
    };
    let count_ok = uavs < free;
    let count = format!("{uavs} UAVs {} {free} free cells", if count_ok { "<" } else { "≥" });
    Guarantee {
        promise: "every UAV reaches its goal in finite time (not necessarily all at once)".to_owned(),
        applies: graph_ok && count_ok,
        conditions: format!("{graph}; {count}"),
    }
}
