//! The physics thread: steps the firmware and the simulator every `physics_dt` of wall time.

use crate::Shared;
use std::time::{Duration, Instant};

/// Behind by more than this many steps (a stalled machine: a second at the default step), the thread drops the backlog
/// instead of replaying it in a burst: simulated time then lags wall time.
const MAX_CATCH_UP_STEPS: u32 = 100;

pub(crate) fn run(shared: &Shared, physics_dt: Duration) {
    let mut next_step = Instant::now() + physics_dt;
    while !shared.stopping() {
        let now = Instant::now();
        if now < next_step {
            std::thread::sleep((next_step - now).min(crate::POLL_INTERVAL));
            continue;
        }
        let mut core = shared.core();
        let mut steps = 0;
        while Instant::now() >= next_step && steps < MAX_CATCH_UP_STEPS {
            core.step(Instant::now());
            next_step += physics_dt;
            steps += 1;
        }
        drop(core);
        if steps == MAX_CATCH_UP_STEPS && Instant::now() >= next_step {
            tracing::debug!("tb3 emulator: physics fell behind; dropping the backlog");
            next_step = Instant::now() + physics_dt;
        }
    }
}
