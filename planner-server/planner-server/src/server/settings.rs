//! The settings of `planner-server serve` (`planner.toml`) and their checks: the footprint
//! is named once across the tables, and a value the planner cannot work with is refused,
//! naming its field, before the planner starts ([`ServerError`], which is also `serve`'s).

use fleet_glue::flags::TransportError;
use planner_core::footprint::FootprintSpec;
use planner_core::perception::PerceptionSettings;
use planner_core::planner::{PlanError, RobotPlanner};
use planner_core::safety::SafetySettings;
use proto::keys::Keys;
use proto::PlannerId;
use serde::{de, Deserialize, Deserializer};

/// Settings of `planner-server serve` (`planner.toml`); every field has a default. `sim`,
/// `eval`, `demo` and `bench` read the same file (`--settings`) for its perception, safety
/// and footprint.
#[derive(Clone, Debug, PartialEq, Deserialize)]
// The derived reading is wrapped by the `Deserialize` impl below, which checks `footprint`
// against the `[safety]` footprint keys.
#[serde(remote = "Self", default, deny_unknown_fields)]
pub struct ServerSettings {
    /// Key prefix of the fleet. Default `fleet`.
    pub prefix: String,
    /// This planner's id: its status key is `<prefix>/planner/<id>/status`. Default `main`.
    pub planner_id: String,
    /// A command's deadline after the stamp of the scan it answers, ms, on the robot's
    /// clock. Default 150: the LiDAR period (200 ms at 5 Hz) less a margin, so that a
    /// robot never drives on an answer to a scan older than its newest.
    pub deadline_ms: u64,
    /// A scan that waited longer than this for a planning thread is shed when a thread gets
    /// to it, ms. Default 100.
    pub scan_budget_ms: u64,
    /// A scan is shed at the door when the queue ahead of it would take longer than this to
    /// plan, ms: past capacity, answered scans wait at most about this long, and the others
    /// cost only their reception. At most `scan_budget_ms`. Default 20.
    pub queue_wait_ms: u64,
    /// How long a scan waits for the odometry of its own instant when it overtook it on
    /// the way, ms; then the newest pose is used. Default 20.
    pub odom_wait_ms: u64,
    /// Past capacity: a robot of this planner's whose scans have gone this long unplanned,
    /// and whose scan finds the queue full, takes the place of the queued robot served most
    /// recently (if that one was served more than 50 ms later), so that the answers go to
    /// the robots about to stop rather than to those whose scans happen to land while the
    /// door is open, ms. Default 150: half the agent's default hold, so that the answer can
    /// come before the robot stops. 0: a robot served clearly longer ago always may.
    pub rescue_after_ms: u64,
    /// A goal farther than this from the origin of the robots' frame is refused (a forged or
    /// corrupted frame, not a place a robot can drive to), m. Default 1000.
    pub max_goal_range_m: f64,
    /// Publish telemetry (models, h values, solve time) for every plan. Default true.
    pub telemetry: bool,
    /// Plan steps kept per robot for the status figures, at most [`MAX_SOLVE_WINDOW`].
    /// Default 1000.
    pub solve_window: usize,
    /// Threads that plan, each taking the next robot with a scan. Default 0: one per core
    /// this process may run on.
    pub planning_threads: usize,
    /// The robot's size: `"burger"`, `"waffle"`, `"waffle-pi"`, a disc `{ radius_m, offset_m }`
    /// or `{ polygon = [[x, y], ...] }` ([`FootprintSpec`]). Its disc replaces
    /// `safety.footprint_offset_m` and `footprint_radius_m` when the settings are resolved
    /// ([`ServerSettings::resolve`], which [`serve`](super::serve) calls). Default `None`:
    /// not named, the Burger (`safety`'s own defaults). A file that writes those `[safety]`
    /// keys names a disc with them, and `footprint` is that disc; a file may not write both.
    /// A named footprint also wins over a simulated world's robot
    /// (`planner_server::sim::safety_for`).
    pub footprint: Option<FootprintSpec>,
    pub perception: PerceptionSettings,
    pub safety: SafetySettings,
}

/// The `[safety]` keys that give the footprint's disc directly.
const SAFETY_FOOTPRINT_KEYS: [&str; 2] = ["footprint_offset_m", "footprint_radius_m"];

impl<'de> Deserialize<'de> for ServerSettings {
    /// The derived reading, with one rule across the tables: `footprint` and `[safety]`'s
    /// `footprint_offset_m` / `footprint_radius_m` both say how big the robot is, so a file
    /// sets one or the other, and the `[safety]` keys alone name that disc as `footprint`.
    /// Read through a table first, to see which keys the file wrote; toml's messages then
    /// name the key's path (`in safety.cruise_speed_mps`) rather than its line.
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(deserializer)?;
        let in_safety: Vec<&str> = match table.get("safety") {
            Some(toml::Value::Table(safety)) => SAFETY_FOOTPRINT_KEYS
                .into_iter()
                .filter(|k| safety.contains_key(*k))
                .collect(),
            _ => Vec::new(),
        };
        let named = table.contains_key("footprint");
        let mut settings = ServerSettings::deserialize(toml::Value::Table(table))
            .map_err(|e| de::Error::custom(e.to_string().trim_end()))?;
        if in_safety.is_empty() {
            return Ok(settings);
        }
        let keys = in_safety.join("` and `");
        if named {
            return Err(de::Error::custom(format!(
                "`footprint` and `[safety] {keys}` both set the robot's footprint: keep \
                 `footprint` (a model, a disc or a polygon, whose disc becomes the [safety] \
                 values) or the [safety] keys, not both"
            )));
        }
        let disc = FootprintSpec::Disc {
            offset_m: settings.safety.footprint_offset_m,
            radius_m: settings.safety.footprint_radius_m,
        };
        disc.validate()
            .map_err(|e| de::Error::custom(format!("`[safety] {keys}`: {e}")))?;
        settings.footprint = Some(disc);
        Ok(settings)
    }
}

impl Default for ServerSettings {
    fn default() -> Self {
        Self {
            prefix: "fleet".into(),
            planner_id: "main".into(),
            deadline_ms: 150,
            scan_budget_ms: 100,
            queue_wait_ms: 20,
            odom_wait_ms: 20,
            rescue_after_ms: 150,
            max_goal_range_m: 1000.0,
            telemetry: true,
            solve_window: 1000,
            planning_threads: 0,
            footprint: None,
            perception: PerceptionSettings::default(),
            safety: SafetySettings::default(),
        }
    }
}

/// A refused server setting or a failure of the service.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("planner setting `{field}`: {reason}")]
    Setting { field: &'static str, reason: String },
    #[error(transparent)]
    Transport(#[from] TransportError),
}

impl ServerSettings {
    pub fn validate(&self) -> Result<(), ServerError> {
        let bad = |field: &'static str, reason: String| ServerError::Setting { field, reason };
        Keys::new(&self.prefix).map_err(|e| bad("prefix", e.to_string()))?;
        PlannerId::new(self.planner_id.clone()).map_err(|e| bad("planner_id", e.to_string()))?;
        if self.deadline_ms == 0 {
            return Err(bad("deadline_ms", "must be positive".into()));
        }
        if self.scan_budget_ms == 0 {
            return Err(bad("scan_budget_ms", "must be positive".into()));
        }
        if self.queue_wait_ms == 0 || self.queue_wait_ms > self.scan_budget_ms {
            return Err(bad(
                "queue_wait_ms",
                format!(
                    "{} ms: must be positive and at most scan_budget_ms ({} ms)",
                    self.queue_wait_ms, self.scan_budget_ms
                ),
            ));
        }
        if !(self.max_goal_range_m.is_finite() && self.max_goal_range_m > 0.0) {
            return Err(bad(
                "max_goal_range_m",
                format!("{} m: must be a positive number", self.max_goal_range_m),
            ));
        }
        if self.solve_window == 0 || self.solve_window > MAX_SOLVE_WINDOW {
            return Err(bad(
                "solve_window",
                format!(
                    "{}: must be from 1 to {MAX_SOLVE_WINDOW} (each robot's window is allocated when it joins)",
                    self.solve_window
                ),
            ));
        }
        if let Some(footprint) = &self.footprint {
            footprint
                .validate()
                .map_err(|e| bad("footprint", e.to_string()))?;
        }
        // The planner's own check, the one every plan loop's planner passes.
        match RobotPlanner::new(self.perception, self.resolved_safety()) {
            Ok(_) => Ok(()),
            Err(PlanError::Perception(e)) => Err(bad("perception", e.to_string())),
            Err(PlanError::Safety(e)) => Err(bad("safety", e.to_string())),
        }
    }

    /// `safety` with the footprint's disc in `footprint_offset_m` and `footprint_radius_m`
    /// when one is named, else `safety` as it is.
    pub fn resolved_safety(&self) -> SafetySettings {
        match &self.footprint {
            Some(footprint) => footprint.applied_to(self.safety),
            None => self.safety,
        }
    }

    /// Validates the settings and writes the footprint's disc into `safety`: what the
    /// planners then plan with. `footprint` stays, so that a simulation knows it was named.
    pub fn resolve(&mut self) -> Result<(), ServerError> {
        self.validate()?;
        self.safety = self.resolved_safety();
        Ok(())
    }
}

/// The largest `solve_window`: 800 KB a robot.
pub const MAX_SOLVE_WINDOW: usize = 100_000;
