use super::*;

const MS: u64 = 1_000_000;

#[test]
fn a_held_up_scan_shows_its_delay_whatever_the_clock_offset() {
    for offset_ns in [0u64, 7_000 * MS, 123_456_789_000] {
        let mut d = ArrivalDelay::default();
        // Every 100 ms, 2 ms on the way; the fifth held up 300 ms more.
        let mut last = 0;
        for k in 0..10u64 {
            let stamp = 1_000 * MS + k * 100 * MS;
            let held = if k == 5 { 300 * MS } else { 0 };
            last = d.observe(1, stamp, stamp + offset_ns + 2 * MS + held);
            if k == 5 {
                assert_eq!(last, 300 * MS);
            }
        }
        assert_eq!(last, 0);
    }
}

#[test]
fn a_backlog_that_grows_reads_as_growing_delays() {
    let mut d = ArrivalDelay::default();
    let delays: Vec<u64> = (0..20u64)
        .map(|k| {
            let stamp = k * 10 * MS;
            // Each scan waits 5 ms longer than the one before.
            d.observe(1, stamp, stamp + MS + k * 5 * MS)
        })
        .collect();
    assert_eq!(delays[0], 0);
    assert_eq!(delays[19], 95 * MS);
}

#[test]
fn a_restarted_agent_and_a_drifting_clock_start_over() {
    let mut d = ArrivalDelay::default();
    assert_eq!(d.observe(1, 5 * MS, 1_000 * MS), 0);
    // A new epoch: a new clock, much further behind; no delay is invented.
    assert_eq!(d.observe(2, 0, 2_000 * MS), 0);
    // The planner's clock gains 1 ms a second on the robot's: after two windows the
    // minimum has followed, and a scan on time reads on time again.
    let mut last = 0;
    for s in 0..20u64 {
        let stamp = s * 1_000 * MS;
        last = d.observe(2, stamp, 2_000 * MS + stamp + s * MS);
    }
    assert!(last <= 10 * MS, "{last}");
}
