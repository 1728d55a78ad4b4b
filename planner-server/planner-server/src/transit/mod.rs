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

/// The span of one window of the minimum, ns.
const WINDOW_NS: u64 = 5_000_000_000;

/// One robot's arrival delays.
#[derive(Clone, Debug, Default)]
pub struct ArrivalDelay {
    epoch: Option<u64>,
    window_start_ns: u64,
    current_min_ns: Option<i128>,
    previous_min_ns: Option<i128>,
}

impl ArrivalDelay {
    /// A scan of `epoch` stamped `stamp_ns` on the robot's clock arrived at `arrival_ns` on
    /// the planner's: how much later than the quickest of its recent scans, ns. A new epoch
    /// (the agent restarted, its clock with it) starts over.
    pub fn observe(&mut self, epoch: u64, stamp_ns: u64, arrival_ns: u64) -> u64 {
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
        let offset_ns = i128::from(arrival_ns) - i128::from(stamp_ns);
        self.current_min_ns = Some(self.current_min_ns.map_or(offset_ns, |m| m.min(offset_ns)));
        let floor = match (self.current_min_ns, self.previous_min_ns) {
            (Some(c), Some(p)) => c.min(p),
            (Some(c), None) => c,
            (None, _) => offset_ns,
        };
        u64::try_from(offset_ns - floor).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests;
