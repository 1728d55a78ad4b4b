//! The robot's localisation under its odometry: when the robot runs one (Nav2's AMCL on
//! `amcl_pose`, `[ros2] localisation_topic`), the pose the fleet sees is the map's.
//!
//! Odometry drifts (a few per cent of the distance driven), so poses placed by `initial_pose`
//! alone drift apart from robot to robot and from the walls. A localisation message stamped
//! `t` says where the robot was in the map at `t`; with the robot's odometry at `t` (taken
//! from a short history of odometry frames, interpolated between the two around `t`) it gives
//! where the odometry frame sits in the map:
//!
//! ```text
//! map_from_odom = map_from_robot(t) * inverse(odom_from_robot(t))
//! ```
//!
//! Every odometry frame after it is reported as `map_from_odom * odom_from_robot`: the pose
//! moves with odometry between localisation messages (AMCL publishes on its updates only,
//! about every 0.25 m or 0.2 rad driven) and jumps only when one corrects it. Until the first
//! message, odometry is placed by `initial_pose` as without localisation. The map is then the
//! fleet's world frame: every robot of a fleet must localise in the same map, and goals are
//! map coordinates. Both stamps are the robot's ROS clock, so no clock of the agent enters.
//!
//! Pure: no Zenoh, no clock reads. The `ros2` driver keeps one [`Localiser`] per robot.

use super::convert::{self, PoseRefusal};
use super::msgs;
use proto::{wrap_angle, Pose2};
use std::collections::VecDeque;

/// How far a localisation's stamp may be from the nearest odometry frame kept, ns: a message
/// further from every frame is skipped, as the odometry at its stamp is not known.
pub const MAX_STAMP_GAP_NS: i64 = 1_000_000_000;

/// How much odometry is kept, ns before the newest frame: AMCL stamps its pose with the
/// scan it used, so its messages arrive a little after the odometry of their stamp.
pub const HISTORY_NS: i64 = 5_000_000_000;

/// At most this many odometry frames are kept, whatever their rate.
pub const HISTORY_MAX_FRAMES: usize = 1024;

/// Why a localisation message is not applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalisationRefusal {
    #[error("localisation {0}")]
    Pose(#[from] PoseRefusal),
    #[error("localisation stamped {stamp_s:.3} s arrived before any odometry")]
    NoOdometry { stamp_s: f64 },
    #[error(
        "localisation stamped {stamp_s:.3} s is {gap_s:.3} s from the nearest odometry kept \
         (at most 1 s): the odometry at its stamp is not known"
    )]
    FarFromOdometry { stamp_s: f64, gap_s: f64 },
}

/// The frame a goal is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalFrame {
    Map,
    Odom,
}

/// Why a goal from the robot's graph is not passed on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalRefusal {
    #[error("goal {0}")]
    Pose(#[from] PoseRefusal),
    #[error(
        "goal in the map frame, but the robot is not localised in a map (no map->odom on /tf \
         nor a localisation yet, or `frame = odom`): send it in the odometry frame"
    )]
    NotLocalised,
    #[error("goal in frame `{0}`: only the map and odometry frames ([ros2] map_frame, odom_frame) are known")]
    UnknownFrame(String),
}

/// What a localisation message did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction {
    /// Where the odometry frame now sits in the map.
    pub map_from_odom: Pose2,
    /// Whether this was the first message applied: from it on the map is the world frame.
    pub first: bool,
}

/// Odometry history and the latest `map_from_odom` of one robot.
#[derive(Debug, Clone)]
pub struct Localiser {
    /// `[base] initial_pose`: where the odometry frame sits until the first localisation.
    initial: Pose2,
    map_from_odom: Option<Pose2>,
    /// `(stamp_ns, odom_from_robot)`, stamps in increasing order.
    history: VecDeque<(i64, Pose2)>,
}

impl Localiser {
    /// A robot not localised yet, its odometry frame at `initial` (`world_from_odom`).
    pub fn new(initial: Pose2) -> Self {
        Self {
            initial,
            map_from_odom: None,
            history: VecDeque::new(),
        }
    }

    /// Where the odometry frame sits in the fleet's frame: the latest localisation's
    /// `map_from_odom`, or `initial_pose` before the first.
    pub fn world_from_odom(&self) -> Pose2 {
        self.map_from_odom.unwrap_or(self.initial)
    }

    pub fn is_localised(&self) -> bool {
        self.map_from_odom.is_some()
    }

    /// Keeps the odometry frame `odom_from_robot` stamped `stamp_ns` (a finite pose, as
    /// [`convert::odom_from_ros`] passes) and returns the robot's pose in the fleet's frame.
    /// A stamp older than the newest kept (the robot's clock went back) starts the history
    /// anew; a stamp equal to it replaces that frame.
    pub fn odometry(&mut self, stamp_ns: i64, odom_from_robot: Pose2) -> Pose2 {
        if let Some(&(last, _)) = self.history.back() {
            if stamp_ns < last {
                self.history.clear();
            } else if stamp_ns == last {
                self.history.pop_back();
            }
        }
        self.history.push_back((stamp_ns, odom_from_robot));
        while self.history.len() > HISTORY_MAX_FRAMES
            || self
                .history
                .front()
                .is_some_and(|&(t, _)| t < stamp_ns.saturating_sub(HISTORY_NS))
        {
            self.history.pop_front();
        }
        match self.map_from_odom {
            Some(map_from_odom) => {
                let p = map_from_odom.compose(&odom_from_robot);
                Pose2::new(p.x_m, p.y_m, wrap_angle(p.theta_rad))
            }
            // Exactly what the driver reported before localisation existed.
            None => self.initial.compose(&odom_from_robot),
        }
    }

    /// Applies a localisation: the robot was at `map_from_robot` at `stamp_ns` (robot clock).
    /// Refused, and nothing changed, when no odometry kept is within [`MAX_STAMP_GAP_NS`].
    pub fn localise(
        &mut self,
        stamp_ns: i64,
        map_from_robot: Pose2,
    ) -> Result<Correction, LocalisationRefusal> {
        let stamp_s = stamp_ns as f64 * 1e-9;
        let odom_from_robot = self.odometry_at(stamp_ns).map_err(|gap_ns| match gap_ns {
            None => LocalisationRefusal::NoOdometry { stamp_s },
            Some(gap_ns) => LocalisationRefusal::FarFromOdometry {
                stamp_s,
                gap_s: gap_ns as f64 * 1e-9,
            },
        })?;
        let m = map_from_robot.compose(&odom_from_robot.inverse());
        let map_from_odom = Pose2::new(m.x_m, m.y_m, wrap_angle(m.theta_rad));
        let first = self.map_from_odom.replace(map_from_odom).is_none();
        Ok(Correction {
            map_from_odom,
            first,
        })
    }

    /// Applies a `map_frame` -> `odom_frame` transform read off `/tf` (AMCL and slam_toolbox
    /// publish where the odometry frame sits in the map, rather than the robot's pose).
    pub fn set_map_from_odom(&mut self, map_from_odom: Pose2) -> Correction {
        let map_from_odom = Pose2::new(
            map_from_odom.x_m,
            map_from_odom.y_m,
            wrap_angle(map_from_odom.theta_rad),
        );
        let first = self.map_from_odom.replace(map_from_odom).is_none();
        Correction {
            map_from_odom,
            first,
        }
    }

    /// A goal's pose given in the map or the odometry frame, in the fleet's frame: as it is
    /// from the map once localised (the map is then the fleet's frame), and through where
    /// the odometry frame sits from the odometry frame. A map goal before any localisation
    /// is refused: where the map is, is not known.
    pub fn goal_in_world(&self, frame: GoalFrame, pose: Pose2) -> Result<Pose2, GoalRefusal> {
        let p = match frame {
            GoalFrame::Map if self.is_localised() => pose,
            GoalFrame::Map => return Err(GoalRefusal::NotLocalised),
            GoalFrame::Odom => self.world_from_odom().compose(&pose),
        };
        Ok(Pose2::new(p.x_m, p.y_m, wrap_angle(p.theta_rad)))
    }

    /// The odometry at `stamp_ns`: interpolated between the frames around it, or the nearest
    /// frame when it is outside the history. `Err` with the gap to the nearest frame when
    /// that is over [`MAX_STAMP_GAP_NS`] (`None`: no frame at all).
    fn odometry_at(&self, stamp_ns: i64) -> Result<Pose2, Option<i64>> {
        let after = self.history.partition_point(|&(t, _)| t < stamp_ns);
        let before = after.checked_sub(1).and_then(|i| self.history.get(i));
        let (pose, gap_ns) = match (before, self.history.get(after)) {
            (None, None) => return Err(None),
            (Some(&(ta, a)), None) => (a, stamp_ns.saturating_sub(ta)),
            (None, Some(&(tb, b))) => (b, tb.saturating_sub(stamp_ns)),
            (Some(&(ta, a)), Some(&(tb, b))) => {
                // ta < stamp_ns <= tb, so the span is positive.
                let f = (stamp_ns - ta) as f64 / (tb - ta) as f64;
                let pose = Pose2::new(
                    a.x_m + f * (b.x_m - a.x_m),
                    a.y_m + f * (b.y_m - a.y_m),
                    a.theta_rad + f * wrap_angle(b.theta_rad - a.theta_rad),
                );
                (pose, (stamp_ns - ta).min(tb - stamp_ns))
            }
        };
        if gap_ns > MAX_STAMP_GAP_NS {
            return Err(Some(gap_ns));
        }
        Ok(pose)
    }
}

/// The robot's pose in a localisation message and its stamp (ns, robot clock); refused when
/// the pose is not finite or its orientation not a rotation.
pub fn localisation_from_ros(
    msg: &msgs::PoseWithCovarianceStamped,
) -> Result<(i64, Pose2), LocalisationRefusal> {
    let map_from_robot = convert::planar_pose(&msg.pose.pose)?;
    Ok((convert::stamp_ns(msg.header.stamp), map_from_robot))
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn close(a: &Pose2, b: &Pose2, what: &str) {
        let dth = wrap_angle(a.theta_rad - b.theta_rad);
        assert!(
            (a.x_m - b.x_m).abs() < 1e-9 && (a.y_m - b.y_m).abs() < 1e-9 && dth.abs() < 1e-9,
            "{what}: {a:?} vs {b:?}"
        );
    }

    /// A robot drives an arc; `truth(t)` is where it is in the map, its odometry is the
    /// truth seen through a drifted frame (`drift`: where odometry believes the map origin
    /// is, the accumulated error of a few per cent), placed in the fleet's frame by a wrong
    /// `initial_pose`.
    fn truth(t_s: f64) -> Pose2 {
        Pose2::new(1.0, 2.0, 0.3).along_arc(0.2, 0.15, t_s)
    }

    fn drift() -> Pose2 {
        Pose2::new(0.12, -0.07, 0.04)
    }

    fn odom_at(t_s: f64) -> Pose2 {
        drift().compose(&truth(t_s))
    }

    fn stamp(t_s: f64) -> i64 {
        (t_s * 1e9).round() as i64 + 1_765_800_000 * S
    }

    #[test]
    fn before_the_first_localisation_the_pose_is_odometry_placed_by_the_initial_pose() {
        let initial = Pose2::new(1.5, -0.5, 0.25);
        let mut loc = Localiser::new(initial);
        for k in 0..20 {
            let t = 0.05 * f64::from(k);
            let got = loc.odometry(stamp(t), odom_at(t));
            assert_eq!(got, initial.compose(&odom_at(t)), "bit for bit as before");
        }
        assert!(!loc.is_localised());
        assert_eq!(loc.world_from_odom(), initial);
    }

    #[test]
    fn a_localisation_puts_a_drifted_robot_at_the_truth_then_odometry_carries_it() {
        let mut loc = Localiser::new(Pose2::new(0.9, 2.1, 0.2));
        let at = |k: i32| 0.05 * f64::from(k);
        for k in 0..=40 {
            loc.odometry(stamp(at(k)), odom_at(at(k)));
        }
        // The odometry frame is off by `drift` (and the initial pose was a guess): the
        // reported pose is not the truth.
        let before = loc.odometry(stamp(at(40)), odom_at(at(40)));
        assert!(
            (before.x_m - truth(at(40)).x_m).abs() > 0.05,
            "{before:?} should be off"
        );
        // AMCL's pose for the scan of 0.25 s ago, which arrives now.
        let c = loc
            .localise(stamp(at(35)), truth(at(35)))
            .expect("within the history");
        assert!(c.first);
        close(&c.map_from_odom, &drift().inverse(), "map_from_odom");
        // From the next odometry frame on, the reported pose is the truth, and it moves
        // with odometry.
        for k in 41..=80 {
            close(
                &loc.odometry(stamp(at(k)), odom_at(at(k))),
                &truth(at(k)),
                "after",
            );
        }
        let again = loc.localise(stamp(at(78)), truth(at(78))).expect("applied");
        assert!(!again.first);
        close(&again.map_from_odom, &drift().inverse(), "unchanged");
    }

    /// A localisation stamped between two odometry frames takes the odometry interpolated
    /// between them (exact here, as the robot drives straight at constant speed).
    #[test]
    fn a_stamp_between_frames_takes_the_interpolated_odometry() {
        let drift = Pose2::new(-0.3, 0.2, -0.1);
        let truth = |t: f64| Pose2::new(1.0 + 0.2 * t, 0.5, 0.0);
        let mut loc = Localiser::new(Pose2::default());
        for k in 0..=10 {
            let t = 0.05 * f64::from(k);
            loc.odometry(stamp(t), drift.compose(&truth(t)));
        }
        let c = loc.localise(stamp(0.237), truth(0.237)).expect("applied");
        close(&c.map_from_odom, &drift.inverse(), "interpolated");
    }

    #[test]
    fn a_correction_jumps_the_pose_only_when_it_comes() {
        let mut loc = Localiser::new(Pose2::default());
        loc.odometry(stamp(0.0), odom_at(0.0));
        loc.localise(stamp(0.0), truth(0.0)).expect("applied");
        let p1 = loc.odometry(stamp(0.1), odom_at(0.1));
        close(&p1, &truth(0.1), "localised");
        // AMCL now says the robot is 10 cm further along x in the map than it was: the next
        // odometry frame shows the jump, and the ones after it move from there.
        let corrected = Pose2::new(truth(0.1).x_m + 0.1, truth(0.1).y_m, truth(0.1).theta_rad);
        loc.localise(stamp(0.1), corrected).expect("applied");
        let p2 = loc.odometry(stamp(0.2), odom_at(0.2));
        close(
            &p2,
            &Pose2::new(truth(0.2).x_m + 0.1, truth(0.2).y_m, truth(0.2).theta_rad),
            "jumped",
        );
    }

    #[test]
    fn a_non_finite_localisation_is_refused_and_changes_nothing() {
        let mut msg = msgs::PoseWithCovarianceStamped::default();
        msg.pose.pose.position.x = f64::NAN;
        assert_eq!(
            localisation_from_ros(&msg),
            Err(LocalisationRefusal::Pose(PoseRefusal::NotFinite(
                "pose.pose.position.x"
            )))
        );
        msg.pose.pose.position.x = 1.0;
        msg.pose.pose.orientation.w = f64::INFINITY;
        assert!(localisation_from_ros(&msg).is_err());
        msg.pose.pose.orientation.w = 0.0;
        assert!(matches!(
            localisation_from_ros(&msg),
            Err(LocalisationRefusal::Pose(PoseRefusal::NotARotation(_)))
        ));
        msg.pose.pose.orientation.w = 1.0;
        msg.header.stamp = msgs::Time { sec: 7, nanosec: 5 };
        assert_eq!(
            localisation_from_ros(&msg),
            Ok((7 * S + 5, Pose2::new(1.0, 0.0, 0.0)))
        );
        // A refused pose is never handed to the localiser: the driver counts it and moves on.
        let initial = Pose2::new(0.5, 0.5, 0.0);
        let loc = Localiser::new(initial);
        assert_eq!(loc.world_from_odom(), initial);
    }

    #[test]
    fn a_stamp_far_from_every_odometry_frame_is_skipped() {
        let mut loc = Localiser::new(Pose2::default());
        assert!(matches!(
            loc.localise(stamp(0.0), truth(0.0)),
            Err(LocalisationRefusal::NoOdometry { .. })
        ));
        for k in 0..=10 {
            let t = 10.0 + 0.1 * f64::from(k);
            loc.odometry(stamp(t), odom_at(t));
        }
        for t in [8.9, 12.1] {
            let e = loc.localise(stamp(t), truth(t)).expect_err("too far");
            assert!(
                matches!(e, LocalisationRefusal::FarFromOdometry { gap_s, .. } if gap_s > 1.0),
                "{e}"
            );
        }
        assert!(!loc.is_localised(), "nothing applied");
        // Within a second of the newest frame: the nearest frame stands in.
        loc.localise(stamp(11.0), truth(11.0))
            .expect("at the newest frame");
        close(&loc.world_from_odom(), &drift().inverse(), "applied");
        // A gap of 3 s in odometry: a stamp in its middle is 1.5 s from both sides.
        loc.odometry(stamp(14.0), odom_at(14.0));
        assert!(loc.localise(stamp(12.5), truth(12.5)).is_err());
    }

    #[test]
    fn the_history_is_bounded_and_a_clock_going_back_restarts_it() {
        let mut loc = Localiser::new(Pose2::default());
        for k in 0..5000 {
            loc.odometry(k * S / 100, Pose2::new(0.001 * k as f64, 0.0, 0.0));
        }
        assert!(loc.history.len() <= HISTORY_MAX_FRAMES);
        let span = loc.history.back().map(|b| b.0).unwrap_or(0)
            - loc.history.front().map(|f| f.0).unwrap_or(0);
        assert!(span <= HISTORY_NS, "{span}");
        loc.odometry(S, Pose2::default());
        assert_eq!(loc.history.len(), 1, "the robot's clock went back");
        loc.odometry(S, Pose2::new(1.0, 0.0, 0.0));
        assert_eq!(loc.history.len(), 1, "a repeated stamp replaces its frame");
    }

    /// Interpolation takes the short way round across ±π.
    #[test]
    fn headings_are_interpolated_the_short_way() {
        let mut loc = Localiser::new(Pose2::default());
        loc.odometry(0, Pose2::new(0.0, 0.0, 3.1));
        loc.odometry(S / 10, Pose2::new(0.0, 0.0, -3.1));
        let c = loc.localise(S / 20, Pose2::default()).expect("applied");
        // Halfway between 3.1 and -3.1 the short way is π: map_from_odom turns by -π.
        assert!(
            (wrap_angle(c.map_from_odom.theta_rad + std::f64::consts::PI)).abs() < 1e-9,
            "{c:?}"
        );
    }

    #[test]
    fn goals_from_either_frame_land_in_the_fleets_frame() {
        // Placed by the initial pose: an odometry goal goes through it, a map goal is refused.
        let mut l = Localiser::new(Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        close(
            &l.goal_in_world(GoalFrame::Odom, Pose2::new(0.5, 0.0, 0.0))
                .expect("odom"),
            &Pose2::new(1.0, 2.5, std::f64::consts::FRAC_PI_2),
            "odometry goal by the initial pose",
        );
        assert_eq!(
            l.goal_in_world(GoalFrame::Map, Pose2::new(3.0, 3.0, 0.0)),
            Err(GoalRefusal::NotLocalised)
        );
        // Localised by /tf: the map is the frame; odometry goals go through map->odom.
        let c = l.set_map_from_odom(Pose2::new(-1.0, 0.0, std::f64::consts::PI));
        assert!(c.first && l.is_localised());
        close(
            &l.goal_in_world(GoalFrame::Map, Pose2::new(3.0, 3.0, 0.5))
                .expect("map"),
            &Pose2::new(3.0, 3.0, 0.5),
            "map goal as it is",
        );
        close(
            &l.goal_in_world(GoalFrame::Odom, Pose2::new(1.0, 0.0, 0.0))
                .expect("odom"),
            &Pose2::new(-2.0, 0.0, std::f64::consts::PI),
            "odometry goal through map->odom",
        );
        // And odometry after it is placed by it.
        close(
            &l.odometry(S, Pose2::new(1.0, 0.0, 0.0)),
            &Pose2::new(-2.0, 0.0, std::f64::consts::PI),
            "odometry through map->odom",
        );
    }
}
