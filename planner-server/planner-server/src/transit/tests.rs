use super::*;

const MS: u64 = 1_000_000;

/// The delay of a scan that must not read as from the future.
fn held(d: &mut ArrivalDelay, epoch: u64, stamp_ns: u64, arrival_ns: u64) -> u64 {
    d.observe(epoch, stamp_ns, arrival_ns, MIN_FUTURE_NS)
        .expect("a stamp on the robot's clock")
}

#[test]
fn a_held_up_scan_shows_its_delay_whatever_the_clock_offset() {
    for offset_ns in [0u64, 7_000 * MS, 123_456_789_000] {
        let mut d = ArrivalDelay::default();
        // Every 100 ms, 2 ms on the way; the fifth held up 300 ms more.
        let mut last = 0;
        for k in 0..10u64 {
            let stamp = 1_000 * MS + k * 100 * MS;
            let queued = if k == 5 { 300 * MS } else { 0 };
            last = held(&mut d, 1, stamp, stamp + offset_ns + 2 * MS + queued);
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
            held(&mut d, 1, stamp, stamp + MS + k * 5 * MS)
        })
        .collect();
    assert_eq!(delays[0], 0);
    assert_eq!(delays[19], 95 * MS);
}

#[test]
fn a_restarted_agent_and_a_drifting_clock_start_over() {
    let mut d = ArrivalDelay::default();
    assert_eq!(held(&mut d, 1, 5 * MS, 1_000 * MS), 0);
    // A new epoch: a new clock, much further behind; no delay is invented.
    assert_eq!(held(&mut d, 2, 0, 2_000 * MS), 0);
    // The planner's clock gains 1 ms a second on the robot's: after two windows the
    // minimum has followed, and a scan on time reads on time again.
    let mut last = 0;
    for s in 0..20u64 {
        let stamp = s * 1_000 * MS;
        last = held(&mut d, 2, stamp, 2_000 * MS + stamp + s * MS);
    }
    assert!(last <= 10 * MS, "{last}");
}

#[test]
fn a_stamp_from_the_future_is_refused_and_the_scans_after_it_read_on_time() {
    let mut d = ArrivalDelay::default();
    for k in 0..5u64 {
        let stamp = k * 200 * MS;
        held(&mut d, 1, stamp, stamp + 3 * MS);
    }
    // A forged scan of the same epoch, stamped centuries ahead (the fuzzed frames of issue
    // 31): refused, and the floor stays where the real scans put it.
    assert_eq!(d.observe(1, u64::MAX / 2, 1_003 * MS, MIN_FUTURE_NS), None);
    assert_eq!(
        d.observe(1, 9_000_000 * MS, 1_004 * MS, MIN_FUTURE_NS),
        None
    );
    for k in 5..40u64 {
        let stamp = k * 200 * MS;
        assert_eq!(held(&mut d, 1, stamp, stamp + 3 * MS), 0, "scan {k}");
    }
}

#[test]
fn a_robot_clock_that_steps_forward_is_followed_after_a_few_scans() {
    let mut d = ArrivalDelay::default();
    for k in 0..5u64 {
        let stamp = k * 200 * MS;
        held(&mut d, 1, stamp, stamp + 3 * MS);
    }
    // The robot's clock jumps 60 s ahead within the epoch: its scans are refused for
    // STEP_FOLLOW_NS (2 s, ten scans at 5 Hz), then the estimator follows the new clock and
    // reads them on time.
    let step = 60_000 * MS;
    let at = |k: u64| (k * 200 * MS + step, k * 200 * MS + 3 * MS);
    let refused = (5..40)
        .take_while(|&k| d.observe(1, at(k).0, at(k).1, MIN_FUTURE_NS).is_none())
        .count();
    assert_eq!(refused, 10);
    for k in 16..40 {
        assert_eq!(held(&mut d, 1, at(k).0, at(k).1), 0, "scan {k}");
    }
}

#[test]
fn forged_stamps_between_real_scans_never_move_the_clock() {
    let mut d = ArrivalDelay::default();
    // Real scans every 200 ms, and between each two, four forged ones 50 ms apart whose
    // stamps agree with each other: for a minute, none is taken and every real one reads on
    // time.
    for k in 0..300u64 {
        let stamp = k * 200 * MS;
        assert_eq!(held(&mut d, 1, stamp, stamp + 3 * MS), 0, "scan {k}");
        for f in 1..5u64 {
            let arrival = stamp + f * 50 * MS;
            assert_eq!(
                d.observe(1, u64::MAX / 2 + arrival, arrival, MIN_FUTURE_NS),
                None
            );
        }
    }
}

#[test]
fn a_forged_stamp_before_any_real_scan_is_followed_away_from_after_two_seconds() {
    let mut d = ArrivalDelay::default();
    // The forged frame comes first, of the robot's epoch, stamped centuries ahead: it sets
    // the floor, and the real scans after it read as centuries late.
    assert_eq!(d.observe(1, u64::MAX / 2, 0, MIN_FUTURE_NS), Some(0));
    let late = (1..40u64)
        .take_while(|&k| {
            let stamp = k * 200 * MS;
            held(&mut d, 1, stamp, stamp + 3 * MS) > MIN_BEHIND_NS
        })
        .count();
    // Ten scans at 5 Hz (STEP_FOLLOW_NS), then the real clock is the floor.
    assert_eq!(late, 10);
    for k in 12..40u64 {
        let stamp = k * 200 * MS;
        assert_eq!(held(&mut d, 1, stamp, stamp + 3 * MS), 0, "scan {k}");
    }
}

#[test]
fn a_robot_clock_that_steps_back_is_followed_and_a_real_backlog_is_not() {
    let mut d = ArrivalDelay::default();
    for k in 0..5u64 {
        let stamp = 100_000 * MS + k * 200 * MS;
        held(&mut d, 1, stamp, k * 200 * MS + 3 * MS);
    }
    // A link that holds every scan 5 s for 4 s: a backlog, read as one, not followed.
    for k in 5..25u64 {
        let stamp = 100_000 * MS + k * 200 * MS;
        assert!(held(&mut d, 1, stamp, k * 200 * MS + 5_000 * MS) >= 4_990 * MS);
    }
    // The robot's clock steps back 60 s: read late for 2 s, then followed.
    let late = (25..90u64)
        .take_while(|&k| {
            let stamp = 40_000 * MS + k * 200 * MS;
            held(&mut d, 1, stamp, k * 200 * MS + 3 * MS) > MIN_BEHIND_NS
        })
        .count();
    assert_eq!(late, 10);
}

#[test]
fn forged_old_stamps_between_real_scans_never_move_the_clock() {
    let mut d = ArrivalDelay::default();
    // Between each two real scans, four forged ones stamped near zero: read as late and shed,
    // and the real ones read on time throughout.
    for k in 0..300u64 {
        let stamp = 1_000_000_000 * MS + k * 200 * MS;
        assert_eq!(held(&mut d, 1, stamp, k * 200 * MS + 3 * MS), 0, "scan {k}");
        for f in 1..5u64 {
            let arrival = k * 200 * MS + f * 50 * MS;
            assert!(held(&mut d, 1, f, arrival) > MIN_BEHIND_NS);
        }
    }
}
