//! The agent's safety rule for commands, pure and clocked from outside: a command is applied
//! only if it is for this robot, answers a scan of this run of the agent (the epoch) that the
//! agent has published, is young enough on the agent's own clock whatever deadline the
//! planner wrote, arrives before its deadline and answers a newer scan than the last one
//! applied; it is held for at most the hold time, then the robot stops until a fresh command
//! arrives. The gate follows one planner at a time: the one whose command it last applied,
//! until that planner's liveliness token goes or it stays silent for the hold time; commands
//! of other planners meanwhile are counted and refused, so that two planners answering the
//! same scans never take turns at the wheel. Nothing from the network can keep a robot moving longer than that, and nothing
//! the network sends can lock the robot out of later real commands.

use proto::msg::Command;
use proto::{PlannerId, RobotId};

/// What the gate did with a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Applied,
    /// Arrived after its deadline.
    Late,
    /// Answers an older scan than the command being held.
    Stale,
    /// Answers the same scan as the command being held.
    Duplicate,
    /// Addressed to another robot.
    WrongRobot,
    /// A velocity that is not finite.
    Invalid,
    /// Echoes another epoch: an answer to a previous run of the agent (or a forgery).
    OtherRun,
    /// Answers a scan seq this run has not published (yet): a forgery, which would otherwise
    /// make every later real command look stale.
    Unpublished,
    /// Its scan is older than the agent's own limit (`max_command_age_ms`), or stamped in
    /// the agent's future, whatever deadline it carries.
    TooOld,
    /// From another planner than the one the gate follows, while that one is live.
    OtherPlanner,
}

impl Verdict {
    /// The verdict's name in logs and recordings: `applied`, `late`, `stale`, `duplicate`,
    /// `wrong_robot`, `invalid`, `other_run`, `unpublished`, `too_old`, `other_planner` (the
    /// [`GateStats`] field that counts it).
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Applied => "applied",
            Verdict::Late => "late",
            Verdict::Stale => "stale",
            Verdict::Duplicate => "duplicate",
            Verdict::WrongRobot => "wrong_robot",
            Verdict::Invalid => "invalid",
            Verdict::OtherRun => "other_run",
            Verdict::Unpublished => "unpublished",
            Verdict::TooOld => "too_old",
            Verdict::OtherPlanner => "other_planner",
        }
    }
}

/// Counts of everything the gate saw, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GateStats {
    pub applied: u64,
    pub late: u64,
    pub stale: u64,
    pub duplicate: u64,
    pub wrong_robot: u64,
    pub invalid: u64,
    pub other_run: u64,
    pub unpublished: u64,
    pub too_old: u64,
    pub other_planner: u64,
    /// Times the gate began to follow another planner than the one it followed.
    pub planner_switches: u64,
    /// Frames that did not decode as a command.
    pub undecodable: u64,
    /// Times the hold ran out and the robot was stopped.
    pub watchdog_stops: u64,
}

impl GateStats {
    /// Every command not applied.
    pub fn rejected(&self) -> u64 {
        self.late
            + self.stale
            + self.duplicate
            + self.wrong_robot
            + self.invalid
            + self.other_run
            + self.unpublished
            + self.too_old
            + self.other_planner
            + self.undecodable
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Held {
    scan_seq: u64,
    v_mps: f64,
    omega_radps: f64,
    until_ns: u64,
}

/// The planner the gate follows (or last followed), and when it last applied one of its
/// commands.
#[derive(Clone, Debug, PartialEq)]
struct Followed {
    planner: PlannerId,
    applied_ns: u64,
    /// False once its liveliness token has gone.
    live: bool,
}

/// The command gate of one robot.
#[derive(Clone, Debug)]
pub struct CommandGate {
    robot: RobotId,
    hold_ns: u64,
    max_age_ns: u64,
    epoch: u64,
    /// The newest scan seq this run has published.
    last_published_seq: Option<u64>,
    last_applied_seq: Option<u64>,
    held: Option<Held>,
    followed: Option<Followed>,
    /// Robot-clock time the last watchdog stop took effect.
    last_stop_ns: Option<u64>,
    stats: GateStats,
}

impl CommandGate {
    /// The gate of `robot` in the run `epoch`: commands are held `hold_ns` and refused when
    /// their scan is older than `max_age_ns` on the robot's clock.
    pub fn new(robot: RobotId, hold_ns: u64, max_age_ns: u64, epoch: u64) -> Self {
        Self {
            robot,
            hold_ns,
            max_age_ns,
            epoch,
            last_published_seq: None,
            last_applied_seq: None,
            held: None,
            followed: None,
            last_stop_ns: None,
            stats: GateStats::default(),
        }
    }

    /// Records that the scan `seq` has been published: commands may answer it from now on.
    pub fn published(&mut self, seq: u64) {
        self.last_published_seq = Some(self.last_published_seq.map_or(seq, |s| s.max(seq)));
    }

    /// Judges `cmd`, arrived at `now_ns` on the robot's clock.
    pub fn offer(&mut self, cmd: &Command, now_ns: u64) -> Verdict {
        let verdict = if cmd.robot != self.robot {
            Verdict::WrongRobot
        } else if !(cmd.v_mps.is_finite() && cmd.omega_radps.is_finite()) {
            Verdict::Invalid
        } else if cmd.epoch != self.epoch {
            Verdict::OtherRun
        } else if self.last_published_seq.is_none_or(|s| cmd.scan_seq > s) {
            Verdict::Unpublished
        } else if cmd.scan_stamp_ns > now_ns || now_ns - cmd.scan_stamp_ns > self.max_age_ns {
            Verdict::TooOld
        } else if now_ns > cmd.deadline_ns {
            Verdict::Late
        } else if self.followed.as_ref().is_some_and(|f| {
            f.live && f.planner != cmd.planner && now_ns < f.applied_ns.saturating_add(self.hold_ns)
        }) {
            Verdict::OtherPlanner
        } else {
            match self.last_applied_seq {
                Some(seq) if cmd.scan_seq == seq => Verdict::Duplicate,
                Some(seq) if cmd.scan_seq < seq => Verdict::Stale,
                _ => Verdict::Applied,
            }
        };
        let counter = match verdict {
            Verdict::Applied => &mut self.stats.applied,
            Verdict::Late => &mut self.stats.late,
            Verdict::Stale => &mut self.stats.stale,
            Verdict::Duplicate => &mut self.stats.duplicate,
            Verdict::WrongRobot => &mut self.stats.wrong_robot,
            Verdict::Invalid => &mut self.stats.invalid,
            Verdict::OtherRun => &mut self.stats.other_run,
            Verdict::Unpublished => &mut self.stats.unpublished,
            Verdict::TooOld => &mut self.stats.too_old,
            Verdict::OtherPlanner => &mut self.stats.other_planner,
        };
        *counter += 1;
        if verdict == Verdict::Applied {
            if self
                .followed
                .as_ref()
                .is_some_and(|f| f.planner != cmd.planner)
            {
                self.stats.planner_switches += 1;
            }
            // A planner's last command (it handed the robot over) is driven like any other,
            // and the next planner's is taken at once.
            self.followed = Some(Followed {
                planner: cmd.planner.clone(),
                applied_ns: now_ns,
                live: !cmd.release,
            });
            self.last_applied_seq = Some(cmd.scan_seq);
            self.held = Some(Held {
                scan_seq: cmd.scan_seq,
                v_mps: cmd.v_mps,
                omega_radps: cmd.omega_radps,
                until_ns: now_ns.saturating_add(self.hold_ns),
            });
        }
        verdict
    }

    /// The planner `planner` is gone (its liveliness token was dropped): if the gate follows
    /// it, the next live planner's command is taken at once instead of after the hold.
    pub fn planner_gone(&mut self, planner: &PlannerId) {
        if let Some(f) = self.followed.as_mut().filter(|f| &f.planner == planner) {
            f.live = false;
        }
    }

    /// The planner the gate follows, if any (one whose token has gone is followed no more).
    pub fn following(&self) -> Option<&PlannerId> {
        self.followed
            .as_ref()
            .filter(|f| f.live)
            .map(|f| &f.planner)
    }

    /// Counts a frame on the command key that was not a command.
    pub fn note_undecodable(&mut self) {
        self.stats.undecodable += 1;
    }

    /// The velocity to drive at `now_ns`: the held command, or zero once its hold is over.
    pub fn velocity(&mut self, now_ns: u64) -> (f64, f64) {
        match self.held {
            Some(h) if now_ns < h.until_ns => (h.v_mps, h.omega_radps),
            Some(_) => {
                self.held = None;
                self.stats.watchdog_stops += 1;
                self.last_stop_ns = Some(now_ns);
                (0.0, 0.0)
            }
            None => (0.0, 0.0),
        }
    }

    /// When the last watchdog stop was commanded (robot clock): the first call of
    /// [`Self::velocity`] after the hold ran out.
    pub fn last_stop_ns(&self) -> Option<u64> {
        self.last_stop_ns
    }

    pub fn stats(&self) -> GateStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn robot() -> RobotId {
        RobotId::new("tb3_0").expect("valid id")
    }

    const EPOCH: u64 = 0x5eed;

    fn planner(id: &str) -> PlannerId {
        PlannerId::new(id).expect("valid id")
    }

    /// A gate whose run has published scans 0 to 1000 and that sets no age limit of its own:
    /// for the rules that do not depend on those.
    fn gate(hold_ns: u64) -> CommandGate {
        let mut g = CommandGate::new(robot(), hold_ns, u64::MAX, EPOCH);
        g.published(1000);
        g
    }

    fn cmd(seq: u64, deadline_ns: u64, v: f64) -> Command {
        Command {
            robot: robot(),
            planner: planner("p1"),
            epoch: EPOCH,
            scan_seq: seq,
            scan_stamp_ns: 0,
            deadline_ns,
            v_mps: v,
            omega_radps: 0.5,
            release: false,
        }
    }

    #[test]
    fn applies_fresh_commands_and_stops_after_the_hold() {
        let mut gate = gate(300 * MS);
        assert_eq!(gate.velocity(0), (0.0, 0.0));
        assert_eq!(
            gate.offer(&cmd(1, 100 * MS, 0.2), 10 * MS),
            Verdict::Applied
        );
        assert_eq!(gate.velocity(309 * MS), (0.2, 0.5));
        assert_eq!(gate.velocity(310 * MS), (0.0, 0.0));
        assert_eq!(gate.stats().watchdog_stops, 1);
        assert_eq!(gate.last_stop_ns(), Some(310 * MS));
        // Stopped until a fresh command comes, and the stop is counted once.
        assert_eq!(gate.velocity(900 * MS), (0.0, 0.0));
        assert_eq!(gate.stats().watchdog_stops, 1);
        assert_eq!(
            gate.offer(&cmd(2, 1000 * MS, 0.1), 950 * MS),
            Verdict::Applied
        );
        assert_eq!(gate.velocity(951 * MS), (0.1, 0.5));
    }

    #[test]
    fn refuses_late_stale_duplicate_foreign_and_invalid_commands() {
        let mut gate = gate(300 * MS);
        assert_eq!(gate.offer(&cmd(5, 100 * MS, 0.2), 101 * MS), Verdict::Late);
        assert_eq!(
            gate.velocity(102 * MS),
            (0.0, 0.0),
            "a late command never moves the robot"
        );
        assert_eq!(
            gate.offer(&cmd(5, 200 * MS, 0.2), 150 * MS),
            Verdict::Applied
        );
        assert_eq!(
            gate.offer(&cmd(5, 200 * MS, 0.3), 151 * MS),
            Verdict::Duplicate
        );
        assert_eq!(gate.offer(&cmd(4, 200 * MS, 0.3), 152 * MS), Verdict::Stale);
        let mut foreign = cmd(6, 200 * MS, 0.3);
        foreign.robot = RobotId::new("tb3_1").expect("valid id");
        assert_eq!(gate.offer(&foreign, 153 * MS), Verdict::WrongRobot);
        assert_eq!(
            gate.offer(&cmd(7, 200 * MS, f64::NAN), 154 * MS),
            Verdict::Invalid
        );
        gate.note_undecodable();
        assert_eq!(
            gate.velocity(160 * MS),
            (0.2, 0.5),
            "the applied command is still held"
        );
        let s = gate.stats();
        assert_eq!((s.applied, s.late, s.duplicate, s.stale), (1, 1, 1, 1));
        assert_eq!((s.wrong_robot, s.invalid, s.undecodable), (1, 1, 1));
        assert_eq!(s.rejected(), 6);
    }

    #[test]
    fn refuses_other_runs_unpublished_seqs_and_old_scans_whatever_their_deadline() {
        let mut g = CommandGate::new(robot(), 300 * MS, 200 * MS, EPOCH);
        let at = |seq: u64, stamp_ms: u64| Command {
            scan_stamp_ns: stamp_ms * MS,
            ..cmd(seq, u64::MAX, 0.2)
        };
        // Nothing published yet: even a well-formed command answers nothing of this run.
        assert_eq!(g.offer(&at(0, 0), 10 * MS), Verdict::Unpublished);
        g.published(3);
        // A previous run's answer (other epoch), however fresh.
        let replay = Command {
            epoch: EPOCH + 1,
            ..at(3, 100)
        };
        assert_eq!(g.offer(&replay, 110 * MS), Verdict::OtherRun);
        // A forged u64::MAX seq is refused and does not lock out the next real command.
        assert_eq!(g.offer(&at(u64::MAX, 100), 110 * MS), Verdict::Unpublished);
        assert_eq!(g.offer(&at(4, 100), 110 * MS), Verdict::Unpublished);
        // An old scan with a generous deadline (u64::MAX): refused on the agent's own clock.
        assert_eq!(g.offer(&at(2, 100), 301 * MS), Verdict::TooOld);
        // Stamped in the agent's future: not one of its scans.
        assert_eq!(g.offer(&at(2, 500), 400 * MS), Verdict::TooOld);
        assert_eq!(
            g.velocity(400 * MS),
            (0.0, 0.0),
            "none of these moved the robot"
        );
        assert_eq!(g.offer(&at(3, 300), 310 * MS), Verdict::Applied);
        assert_eq!(g.velocity(311 * MS), (0.2, 0.5));
        let s = g.stats();
        assert_eq!(
            (s.other_run, s.unpublished, s.too_old, s.applied),
            (1, 3, 2, 1)
        );
        assert_eq!(s.rejected(), 6);
    }

    #[test]
    fn follows_one_planner_until_it_is_gone_or_silent() {
        let mut g = gate(300 * MS);
        let from = |p: &str, seq: u64| Command {
            planner: planner(p),
            ..cmd(seq, u64::MAX, if p == "p1" { 0.1 } else { 0.2 })
        };
        assert_eq!(g.offer(&from("p1", 1), 0), Verdict::Applied);
        // A second planner answering the same and newer scans is refused while p1 is live.
        assert_eq!(g.offer(&from("p2", 1), MS), Verdict::OtherPlanner);
        assert_eq!(g.offer(&from("p2", 2), 2 * MS), Verdict::OtherPlanner);
        assert_eq!(g.offer(&from("p1", 2), 3 * MS), Verdict::Applied);
        assert_eq!(g.velocity(4 * MS), (0.1, 0.5), "p1's command is driven");
        // p1 silent for the hold: p2 is taken.
        assert_eq!(g.offer(&from("p2", 3), 302 * MS), Verdict::OtherPlanner);
        assert_eq!(g.offer(&from("p2", 4), 303 * MS), Verdict::Applied);
        assert_eq!(g.following(), Some(&planner("p2")));
        assert_eq!(g.velocity(304 * MS), (0.2, 0.5));
        // p2's token goes: p1 is taken at once, no hold to wait out.
        g.planner_gone(&planner("p1"));
        assert_eq!(g.offer(&from("p1", 5), 310 * MS), Verdict::OtherPlanner);
        g.planner_gone(&planner("p2"));
        assert_eq!(g.following(), None);
        assert_eq!(g.offer(&from("p1", 6), 311 * MS), Verdict::Applied);
        let s = g.stats();
        assert_eq!((s.other_planner, s.planner_switches, s.applied), (4, 2, 4));
        assert_eq!(s.rejected(), 4);
        // p1 hands the robot over: its last command is driven, p2's next is taken at once.
        let last = Command {
            release: true,
            ..from("p1", 7)
        };
        assert_eq!(g.offer(&last, 320 * MS), Verdict::Applied);
        assert_eq!(g.velocity(321 * MS), (0.1, 0.5));
        assert_eq!(g.following(), None);
        assert_eq!(g.offer(&from("p2", 8), 330 * MS), Verdict::Applied);
        assert_eq!(g.following(), Some(&planner("p2")));
    }

    proptest! {
        /// Whatever arrives, the robot never moves past hold time after the last applied
        /// command, and never on a command that arrived after its deadline.
        #[test]
        fn never_moves_past_the_hold(
            events in proptest::collection::vec((0u64..50, 0u64..400, 0u64..400), 1..60)
        ) {
            let hold_ns = 300 * MS;
            let mut gate = gate(hold_ns);
            let mut now_ns = 0;
            let mut last_applied_at: Option<u64> = None;
            for (seq, slack_ms, gap_ms) in events {
                now_ns += gap_ms * MS;
                let deadline_ns = (now_ns + slack_ms * MS).saturating_sub(200 * MS);
                let verdict = gate.offer(&cmd(seq, deadline_ns, 0.2), now_ns);
                if verdict == Verdict::Applied {
                    prop_assert!(now_ns <= deadline_ns);
                    last_applied_at = Some(now_ns);
                }
                let probe_ns = now_ns + 5 * MS;
                let moving = gate.velocity(probe_ns) != (0.0, 0.0);
                if moving {
                    let at = last_applied_at.expect("moving only after an applied command");
                    prop_assert!(probe_ns < at + hold_ns);
                }
            }
        }
    }
}
