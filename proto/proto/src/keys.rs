//! Key expressions of the fleet (DESIGN section 3), under a configurable prefix so that
//! several fleets can share one router.

use crate::RobotId;

/// Builds every key of one fleet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

/// Why a prefix cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fleet prefix {prefix:?}: {reason}")]
pub struct PrefixError {
    pub prefix: String,
    pub reason: &'static str,
}

impl Default for Keys {
    fn default() -> Self {
        Self {
            prefix: "fleet".into(),
        }
    }
}

impl Keys {
    /// `prefix` is one or more `/`-separated chunks of the robot-id alphabet, such as
    /// `fleet` or `site-a/fleet`: no wildcards, no empty chunks.
    pub fn new(prefix: &str) -> Result<Self, PrefixError> {
        let err = |reason| PrefixError {
            prefix: prefix.to_string(),
            reason,
        };
        if prefix.is_empty() {
            return Err(err("is empty"));
        }
        for chunk in prefix.split('/') {
            if chunk.is_empty() {
                return Err(err("has an empty chunk (leading, trailing or double '/')"));
            }
            if !chunk
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(err(
                    "may hold only ASCII letters, digits, '_', '-' and '/' between chunks",
                ));
            }
        }
        Ok(Self {
            prefix: prefix.to_string(),
        })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    fn robot_key(&self, robot: &RobotId, leaf: &str) -> String {
        format!("{}/{}/{}", self.prefix, robot, leaf)
    }

    pub fn scan(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "scan")
    }
    pub fn odom(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "odom")
    }
    pub fn cmd(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "cmd")
    }
    pub fn goal(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "goal")
    }
    /// Where a robot in filter mode takes its nominal commands from, besides its ROS 2 graph.
    pub fn nominal(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "nominal")
    }
    /// Where a robot's planner says what became of its goal ([`crate::msg::GoalEvent`]).
    pub fn goal_event(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "goal_event")
    }
    pub fn alive(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "alive")
    }
    pub fn telemetry(&self, robot: &RobotId) -> String {
        self.robot_key(robot, "telemetry")
    }
    /// The status queryable of planner `planner_id`.
    pub fn status(&self, planner_id: &crate::PlannerId) -> String {
        format!("{}/planner/{}/status", self.prefix, planner_id)
    }

    /// Every planner's status queryable.
    pub fn all_statuses(&self) -> String {
        format!("{}/planner/*/status", self.prefix)
    }

    /// The liveliness token of planner `planner_id`, which agents watch to know when the
    /// planner they follow is gone.
    pub fn planner_alive(&self, planner_id: &crate::PlannerId) -> String {
        format!("{}/planner/{}/alive", self.prefix, planner_id)
    }
    /// Every planner's liveliness token.
    pub fn all_planners_alive(&self) -> String {
        format!("{}/planner/*/alive", self.prefix)
    }

    /// The planner a key `prefix/planner/<id>/alive` belongs to.
    pub fn planner_of(&self, key: &str) -> Option<crate::PlannerId> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix("/planner/")?;
        crate::PlannerId::new(rest.strip_suffix("/alive")?).ok()
    }

    /// `prefix/*/leaf`: every robot's `leaf` key, for subscribing to the whole fleet.
    pub fn all(&self, leaf: &str) -> String {
        format!("{}/*/{}", self.prefix, leaf)
    }

    /// The robot a key `prefix/<robot>/leaf` belongs to, if it is one of this fleet's.
    pub fn robot_of(&self, key: &str, leaf: &str) -> Option<RobotId> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix('/')?;
        let robot = rest.strip_suffix(leaf)?.strip_suffix('/')?;
        if robot == "planner" {
            return None;
        }
        RobotId::new(robot).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_design_table() {
        let k = Keys::default();
        let r = RobotId::new("tb3_0").expect("valid");
        assert_eq!(k.scan(&r), "fleet/tb3_0/scan");
        assert_eq!(k.odom(&r), "fleet/tb3_0/odom");
        assert_eq!(k.cmd(&r), "fleet/tb3_0/cmd");
        assert_eq!(k.goal(&r), "fleet/tb3_0/goal");
        assert_eq!(k.alive(&r), "fleet/tb3_0/alive");
        assert_eq!(k.telemetry(&r), "fleet/tb3_0/telemetry");
        let p = crate::PlannerId::new("main").expect("valid");
        assert_eq!(k.status(&p), "fleet/planner/main/status");
        assert_eq!(k.planner_alive(&p), "fleet/planner/main/alive");
        assert_eq!(k.all_planners_alive(), "fleet/planner/*/alive");
        assert_eq!(k.all_statuses(), "fleet/planner/*/status");
        assert_eq!(k.planner_of("fleet/planner/main/alive"), Some(p));
        assert_eq!(k.planner_of("fleet/planner/main/status"), None);
        assert_eq!(k.planner_of("fleet/planner/a/b/alive"), None);
        assert_eq!(k.all("scan"), "fleet/*/scan");
        assert_eq!(k.robot_of("fleet/tb3_0/scan", "scan"), Some(r));
        assert_eq!(k.robot_of("other/tb3_0/scan", "scan"), None);
        assert_eq!(k.robot_of("fleet/a/b/scan", "scan"), None);
        assert_eq!(k.robot_of("fleet/planner/scan", "scan"), None);
    }

    #[test]
    fn prefixes_are_checked() {
        assert!(Keys::new("site-a/fleet").is_ok());
        for bad in ["", "/fleet", "fleet/", "a//b", "fl*eet", "a b"] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
        let k = Keys::new("site-a/fleet").expect("valid");
        let r = RobotId::new("r1").expect("valid");
        assert_eq!(k.cmd(&r), "site-a/fleet/r1/cmd");
        assert_eq!(k.robot_of("site-a/fleet/r1/cmd", "cmd"), Some(r));
    }
}
