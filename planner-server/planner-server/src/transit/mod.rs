//! How long a robot's scan was held up on its way to the planner, without synchronised
//! clocks: the difference between the planner's arrival time and the robot's stamp is the
//! clocks' offset plus the transit, and its smallest value over the last few seconds is the
//! offset plus the quickest transit seen. What a scan shows above that minimum is time it
//! spent queued somewhere (in a socket, a router, zenoh's buffers) before it reached the
//! planner's door: a backlog the planner cannot see from its own queue.
//!
//! The minimum is taken over two windows (the current one and the one before), so that it
//! follows a slow drift between the two clocks. A robot's first scans set it; should they
//! themselves come late, the delays after them read short (answers are then sent that the
//! robot refuses as late, the robot's own check), until the window moves on.
//!
//! A forged or corrupted stamp must not move the floor for longer than one frame: a stamp
//! far ahead of the floor is refused, and should such a stamp have come first (before any
//! real scan set the floor), the real scans that then read as hours late, agreeing with each
//! other, are followed after 2 s. The same two rules follow a robot's clock that really
//! stepped, forward or back.

/// The span of one window of the minimum, ns.
const WINDOW_NS: u64 = 5_000_000_000;

/// A scan whose `arrival - stamp` falls more than this below the floor claims to have arrived
/// before it was taken: its stamp is from the future, ns. The real clocks drift by
/// milliseconds a minute; a forged or corrupted stamp jumps by hours. (The planner passes the
/// larger of this and its scan budget: in lockstep, where simulated time outruns the
/// planner's clock, the budget is an hour.)
pub const MIN_FUTURE_NS: u64 = 1_000_000_000;

/// A robot's clock that really stepped forward within one epoch (a ROS clock set by NTP after
/// boot) is followed once its scans have come only from the new clock, each within the
/// tolerance of the one before, for this long, ns, and at least [`STEP_AGREEING`] of them.
/// Frames forged between a robot's real scans never are: each real scan starts the count over.
const STEP_FOLLOW_NS: u64 = 2_000_000_000;

/// See [`STEP_FOLLOW_NS`].
const STEP_AGREEING: u32 = 3;

/// Scans that read later than this behind the floor, ns, are no queue's doing: no socket or
/// router holds a scan for 10 s (and the agent refuses the answer to one that old on its own
/// clock). Read that late, agreeing with each other, for [`STEP_FOLLOW_NS`], they mean the
/// floor itself is wrong (set by a forged stamp before any real scan, or by a clock that
/// stepped back) and are followed. The planner passes the larger of this and its future
/// tolerance.
pub const MIN_BEHIND_NS: u64 = 10_000_000_000;

/// One robot's arrival delays.
#[derive(Clone, Debug, Default)]
pub struct ArrivalDelay {
    epoch: Option<u64>,
    window_start_ns: u64,
    current_min_ns: Option<i128>,
    previous_min_ns: Option<i128>,
    /// Scans from the future in a row: the offset of the last, when the first arrived, and
    /// how many.
    ahead: Option<Run>,
    /// Scans read more than [`MIN_BEHIND_NS`] late in a row, the same way.
    behind: Option<Run>,
}

/// Scans in a row that disagree with the floor and agree with each other: the offset of the
/// last, ns, when the first arrived, ns, and how many.
#[derive(Clone, Copy, Debug)]
struct Run {
    last_offset_ns: i128,
    since_ns: u64,
    count: u32,
}

impl Run {
    /// `run` extended by a scan of offset `offset_ns` that arrived at `arrival_ns`, when it
    /// agrees with the last within `tolerance_ns`; a new run otherwise.
    fn extend(run: Option<Run>, offset_ns: i128, arrival_ns: u64, tolerance_ns: u64) -> Run {
        match run {
            Some(r) if (offset_ns - r.last_offset_ns).abs() < i128::from(tolerance_ns) => Run {
                last_offset_ns: offset_ns,
                since_ns: r.since_ns,
                count: r.count + 1,
            },
            _ => Run {
                last_offset_ns: offset_ns,
                since_ns: arrival_ns,
                count: 1,
            },
        }
    }

    /// Whether the run has lasted long enough to be the robot's clock rather than a forger's.
    fn is_the_clock(&self, arrival_ns: u64) -> bool {
        self.count >= STEP_AGREEING && arrival_ns.saturating_sub(self.since_ns) >= STEP_FOLLOW_NS
    }
}

impl ArrivalDelay {
    /// A scan of `epoch` stamped `stamp_ns` on the robot's clock arrived at `arrival_ns` on
    /// the planner's: how much later than the quickest of its recent scans, ns; `None` for a
    /// stamp more than `future_ns` from the future ([`MIN_FUTURE_NS`]), which is not taken
    /// into the floor (one forged stamp would otherwise make every real scan after it read as
    /// hours late). A new epoch (the agent restarted, its clock with it) starts over.
    pub fn observe(
        &mut self,
        epoch: u64,
        stamp_ns: u64,
        arrival_ns: u64,
        future_ns: u64,
    ) -> Option<u64> {
        let offset_ns = i128::from(arrival_ns) - i128::from(stamp_ns);
        let same_clock = self.epoch == Some(epoch);
        if same_clock && self.is_from_the_future(stamp_ns, arrival_ns, future_ns) {
            let run = Run::extend(self.ahead, offset_ns, arrival_ns, future_ns);
            self.ahead = Some(run);
            if !run.is_the_clock(arrival_ns) {
                return None;
            }
            // The robot's clock did step forward: follow it.
            self.epoch = None;
        } else {
            self.ahead = None;
        }
        let behind_ns = future_ns.max(MIN_BEHIND_NS);
        let far_behind = same_clock
            && self
                .floor_ns()
                .is_some_and(|floor| offset_ns > floor + i128::from(behind_ns));
        if far_behind {
            let run = Run::extend(self.behind, offset_ns, arrival_ns, future_ns);
            self.behind = Some(run);
            if run.is_the_clock(arrival_ns) {
                // The floor was a forged stamp's, or the robot's clock stepped back.
                self.epoch = None;
            }
        } else {
            self.behind = None;
        }
        if self.epoch != Some(epoch) {
            *self = Self {
                epoch: Some(epoch),
                window_start_ns: arrival_ns,
                ..Self::default()
            };
        }
        if arrival_ns.saturating_sub(self.window_start_ns) >= WINDOW_NS {
            self.previous_min_ns = self.current_min_ns;
            self.current_min_ns = None;
            self.window_start_ns = arrival_ns;
        }
        self.current_min_ns = Some(self.current_min_ns.map_or(offset_ns, |m| m.min(offset_ns)));
        let floor = self.floor_ns().unwrap_or(offset_ns);
        Some(u64::try_from(offset_ns - floor).unwrap_or(0))
    }

    /// Whether a frame of the same clock stamped `stamp_ns` that arrived at `arrival_ns`
    /// claims to have arrived more than `future_ns` before it was taken. Without a scan yet,
    /// nothing is.
    pub fn is_from_the_future(&self, stamp_ns: u64, arrival_ns: u64, future_ns: u64) -> bool {
        let offset_ns = i128::from(arrival_ns) - i128::from(stamp_ns);
        self.floor_ns()
            .is_some_and(|floor| offset_ns < floor - i128::from(future_ns))
    }

    /// The smallest `arrival - stamp` of the two windows, ns.
    fn floor_ns(&self) -> Option<i128> {
        match (self.current_min_ns, self.previous_min_ns) {
            (Some(c), Some(p)) => Some(c.min(p)),
            (Some(c), None) | (None, Some(c)) => Some(c),
            (None, None) => None,
        }
    }
}

#[cfg(test)]
mod tests;
