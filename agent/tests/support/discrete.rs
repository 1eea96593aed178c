// A small discrete multi-UAV simulator shared by the coordination tests (included with
// `include!`): no physics, lockstep ticks, each UAV sees the others' intents of the previous
// tick only within sensing range, and flies in a straight line at a fixed number of ticks per
// cell. Every tick checks the safety invariants.
/// Tick period [s]; a power of two so that turn arithmetic is exact.
const DT: f64 = 0.125;
const ARRIVE_TOL: f64 = 0.05;
const RANGE: f64 = 3.0;
/// Collision radius [m] (the default vehicle's).
const RADIUS: f64 = 0.415;

fn c(i: i32, j: i32, k: i32) -> Cell {
    Cell::new(i, j, k)
}

#[derive(Debug, Clone)]
struct UavSpec {
    start: Cell,
    goal: Cell,
    rank: u32,
    /// Ticks to fly one cell.
    ticks_per_cell: u32,
}

/// One simulated UAV: its coordinator, its own map and tracker, and a kinematic body.
struct Flyer {
    coord: Coordinator,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    speed: f64,
    map: LocalMap,
    tracker: NeighbourTracker,
    /// The intent published at the last tick.
    intent: Intent,
    events: Vec<(u64, CoordEvent)>,
    /// Continuous motion: the held chain and the reference the body follows exactly.
    motion: Option<Motion>,
}

/// What one UAV saw and said at one tick, for tests that look inside a run.
#[allow(dead_code)]
struct TickRecord {
    predicted: Vec<Cell>,
    intent: Intent,
    /// The proposal it would have made with no prediction (when asked for).
    without_prediction: Option<Cell>,
}

struct Sim {
    room: Room,
    truth: Occupancy,
    prediction: bool,
    counterfactual: bool,
    tick: u64,
    flyers: Vec<Flyer>,
    min_separation: f64,
    /// One neighbour view in `stale` (0: none) carries the intent of two ticks before, stamped
    /// with its tick, as a late message would; the others that of the tick before.
    stale: u64,
    /// Every UAV's intent published two ticks before.
    older: Vec<Intent>,
    /// Neighbour views that carried an older intent, so far.
    stale_views: u64,
}

impl Sim {
    #[allow(dead_code)]
    fn new(room: Room, obstacles: &[Cell], uavs: &[(Cell, Cell)], policy: PolicyParams) -> Self {
        let specs: Vec<UavSpec> = uavs
            .iter()
            .enumerate()
            .map(|(i, &(start, goal))| UavSpec { start, goal, rank: i as u32, ticks_per_cell: 4 })
            .collect();
        Self::with_specs(room, obstacles, &specs, policy)
    }

    fn with_specs(room: Room, obstacles: &[Cell], uavs: &[UavSpec], policy: PolicyParams) -> Self {
        let mut truth = Occupancy::empty(room);
        obstacles.iter().for_each(|&o| truth.block(o));
        let flyers: Vec<Flyer> = uavs
            .iter()
            .enumerate()
            .map(|(id, u)| {
                let coord = Coordinator::new(id as u32, u.rank, room, u.start, u.goal, policy.clone());
                Flyer {
                    intent: coord.intent(),
                    coord,
                    position: room.centre(u.start),
                    velocity: Vector3::zeros(),
                    speed: room.cell / u.ticks_per_cell as f64,
                    map: LocalMap::new(room),
                    tracker: NeighbourTracker::new(2.0, 5.0),
                    events: Vec::new(),
                    motion: None,
                }
            })
            .collect();
        let older = flyers.iter().map(|f| f.intent).collect();
        Self {
            room,
            truth,
            prediction: true,
            counterfactual: false,
            tick: 0,
            flyers,
            min_separation: f64::INFINITY,
            stale: 0,
            older,
            stale_views: 0,
        }
    }

    /// The same UAVs in continuous motion with the default limits (docs/coordination.md §11).
    #[allow(dead_code)]
    fn continuous(mut self) -> Self {
        let limits = Limits {
            max_speed: 2.0,
            max_accel: 4.905,
            lookahead: 3,
            reach: swarm_agent::motion::reach(RANGE, self.room.cell, RADIUS),
            tick: DT,
            radius: RADIUS,
            arrive_tol: ARRIVE_TOL,
        };
        for f in &mut self.flyers {
            let start = f.coord.intent().occupied;
            f.motion = Some(Motion::new(self.room, limits, start));
        }
        self
    }

    /// The same UAVs, with one neighbour view in `one_in` carrying an intent a tick older
    /// than the rest (drawn per pair of UAVs and tick).
    #[allow(dead_code)]
    fn with_stale_views(mut self, one_in: u64) -> Self {
        self.stale = one_in;
        self
    }

    /// One lockstep tick: everybody observes the same snapshot (intents of the previous
    /// tick, some of the tick before when asked for), decides, publishes; then the bodies move
    /// toward their set-points.
    fn step(&mut self) -> Vec<TickRecord> {
        self.tick += 1;
        let time = self.tick as f64 * DT;
        let snapshot: Vec<(Vector3<f64>, Intent)> = self.flyers.iter().map(|f| (f.position, f.intent)).collect();
        let mut records = Vec::new();
        let mut setpoints = Vec::new();
        for (i, f) in self.flyers.iter_mut().enumerate() {
            let sensed: Vec<Cell> =
                self.truth.blocked_cells().filter(|&o| (self.room.centre(o) - f.position).norm() <= RANGE).collect();
            f.map.observe(&sensed);
            let neighbours: Vec<NeighbourView> = snapshot
                .iter()
                .enumerate()
                .filter(|&(j, (p, _))| j != i && (p - f.position).norm() <= RANGE)
                .map(|(j, (p, intent))| {
                    let draw = SplitMix(self.tick << 32 ^ (i as u64) << 16 ^ j as u64).next();
                    let late = self.stale > 0 && self.tick >= 2 && draw % self.stale == 0;
                    NeighbourView {
                        id: j as u32,
                        cell: self.room.cell_containing(p),
                        intent: Some(if late { self.older[j] } else { *intent }),
                        intent_tick: self.tick - 1 - late as u64,
                    }
                })
                .collect();
            self.stale_views += neighbours.iter().filter(|n| n.intent_tick + 2 == self.tick).count() as u64;
            let seen: Vec<_> = neighbours.iter().filter_map(|n| n.cell.map(|c| (n.id, c))).collect();
            f.tracker.observe(time, &seen);
            let predicted: Vec<Cell> =
                if self.prediction { f.tracker.predictions().map(|(_, c)| c).collect() } else { Vec::new() };
            let barred: Vec<Cell> = f.motion.as_ref().map_or(Vec::new(), |m| m.barred(time));
            let input = CoordInput {
                tick: self.tick,
                time,
                reached: match f.motion.as_mut() {
                    None => self.room.settled_cell(&f.position, &f.velocity, ARRIVE_TOL),
                    Some(m) => {
                        let before = f.coord.intent();
                        m.release(time, &f.position, before.occupied);
                        m.reached(time, before.target, f.coord.goal(), &f.position, &f.velocity)
                    }
                },
                map: &f.map,
                neighbours: &neighbours,
                predicted: &predicted,
                trail: &barred,
            };
            let without_prediction = self
                .counterfactual
                .then(|| {
                    let mut twin = f.coord.clone();
                    twin.step(&CoordInput { predicted: &[], ..input }).intent.proposal
                })
                .flatten();
            let mut out = f.coord.step(&input);
            assert_eq!(out.intent, f.coord.intent());
            if let Some(m) = f.motion.as_mut() {
                out.intent.trail = m.take(&out.intent);
                m.reference(time, Vector3::x());
            }
            f.events.extend(out.events.iter().map(|&e| (self.tick, e)));
            setpoints.push(out.setpoint);
            records.push(TickRecord { predicted, intent: out.intent, without_prediction });
        }
        for ((f, r), older) in self.flyers.iter_mut().zip(&records).zip(&mut self.older) {
            *older = f.intent;
            f.intent = r.intent;
        }
        self.check_invariants();
        for (f, &s) in self.flyers.iter_mut().zip(&setpoints) {
            if let Some(m) = &f.motion {
                (f.position, f.velocity) = m.peek(time + DT);
                continue;
            }
            let to_go = self.room.centre(s) - f.position;
            let step = if to_go.norm() <= f.speed { to_go } else { to_go.normalize() * f.speed };
            f.position += step;
            f.velocity = step / DT;
        }
        self.check_containment();
        records
    }

    /// Continuous motion: every sphere lies inside the cells its UAV holds.
    fn check_containment(&self) {
        for (i, f) in self.flyers.iter().enumerate().filter(|(_, f)| f.motion.is_some()) {
            let held: Vec<Cell> = f.intent.held_cells().collect();
            let home = self.room.cell_containing(&f.position).expect("inside the room");
            let around = (0..27).map(|k| [k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1]);
            for cell in around.map(|d| home.offset(d)) {
                let gap = swarm_agent::motion::distance_to_cell(&self.room, cell, &f.position);
                assert!(
                    held.contains(&cell) || gap >= RADIUS - 1e-9,
                    "tick {}: UAV {i} at {:?} pokes {} m into {cell}, holding {held:?}",
                    self.tick,
                    f.position,
                    RADIUS - gap
                );
            }
        }
    }

    fn check_invariants(&mut self) {
        for (i, a) in self.flyers.iter().enumerate() {
            for held in a.intent.held_cells() {
                assert!(self.truth.is_free(held), "tick {}: UAV {i} holds {held}, not a free cell", self.tick);
            }
            if let Some(t) = a.intent.target {
                assert_eq!(t.manhattan(a.intent.occupied), 1, "tick {}: UAV {i} targets a non-neighbour", self.tick);
            }
            for (j, b) in self.flyers.iter().enumerate().skip(i + 1) {
                for x in a.intent.held_cells() {
                    assert!(
                        b.intent.held_cells().all(|y| y != x),
                        "tick {}: UAVs {i} and {j} both hold {x}: {:?} / {:?}",
                        self.tick,
                        a.intent,
                        b.intent
                    );
                }
                let swap = a.intent.target == Some(b.intent.occupied) && b.intent.target == Some(a.intent.occupied);
                assert!(!swap, "tick {}: UAVs {i} and {j} swap cells", self.tick);
                let separation = (a.position - b.position).norm();
                // In stop motion UAVs settle at cell centres; in continuous motion their spheres
                // stay inside disjoint held cells.
                let closest = if a.motion.is_some() || b.motion.is_some() { 2.0 * RADIUS } else { self.room.cell };
                assert!(separation >= closest - 1e-9, "tick {}: UAVs {i}, {j} {separation} m apart", self.tick);
                self.min_separation = self.min_separation.min(separation);
            }
        }
    }

    /// Steps until `done` or `max_ticks`; returns the tick count at which `done` held.
    fn run_until(&mut self, max_ticks: u64, done: impl Fn(&Sim) -> bool) -> Option<u64> {
        while self.tick < max_ticks {
            self.step();
            if done(self) {
                return Some(self.tick);
            }
        }
        None
    }

    fn all_arrived(&self) -> bool {
        self.flyers.iter().all(|f| f.intent.mode == Mode::Arrived)
    }

    fn report(&self, name: &str) {
        for (i, f) in self.flyers.iter().enumerate() {
            let s = f.coord.stats();
            eprintln!(
                "{name}: UAV {i} moves {} waits {} temporary_goals {} arrival {:?} s stuck {:?} path (last 12) {:?}; goal {}; intent {:?}",
                s.moves,
                s.waits,
                s.temporary_goals,
                s.arrival_time,
                s.stuck,
                s.path.iter().rev().take(12).rev().map(|c| c.0).collect::<Vec<_>>(),
                f.coord.goal(),
                f.intent
            );
        }
        eprintln!("{name}: {} ticks, min separation {:.3} m", self.tick, self.min_separation);
    }
}

fn open_room() -> Room {
    Room { size: [12, 12, 12], cell: 1.0 }
}

/// A tiny seeded generator so that scenario draws do not depend on an extra crate.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn shuffle<T>(v: &mut [T], rng: &mut SplitMix) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.below(i as u64 + 1) as usize);
    }
}
