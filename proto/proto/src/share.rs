//! How several planners share a fleet without talking: every planner sees the same set of
//! live planners (their liveliness tokens) and gives each robot to the planner with the
//! highest score for the pair (rendezvous hashing). All planners reach the same answer from
//! the same set; when a planner goes, only its robots move, spread over the others; when one
//! joins, it takes about its share, from every other planner alike.
//!
//! The score must be the same in every process, whatever it was built with, so it is spelled
//! out here (FNV-1a over the two ids, then the splitmix64 finaliser to spread it) rather than
//! taken from `std`'s hasher, whose algorithm is not promised to stay.

use crate::{PlannerId, RobotId};

/// The score of `planner` for `robot`.
pub fn score(planner: &PlannerId, robot: &RobotId) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let bytes = planner
        .as_str()
        .bytes()
        .chain(std::iter::once(0))
        .chain(robot.as_str().bytes());
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// The planner that plans `robot` among `planners`: the highest score, ties to the greater
/// id. `None` when there is no planner.
pub fn owner<'a>(
    planners: impl IntoIterator<Item = &'a PlannerId>,
    robot: &RobotId,
) -> Option<&'a PlannerId> {
    planners
        .into_iter()
        .max_by(|a, b| (score(a, robot), *a).cmp(&(score(b, robot), *b)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planners(n: usize) -> Vec<PlannerId> {
        (0..n)
            .map(|i| PlannerId::new(format!("p{i}")).expect("id"))
            .collect()
    }

    fn robots(n: usize) -> Vec<RobotId> {
        (0..n)
            .map(|i| RobotId::new(format!("tb3_{i}")).expect("id"))
            .collect()
    }

    /// Pinned: a change here is a change of which planner plans which robot, and planners of
    /// two versions would then disagree. The value was computed independently (Python, FNV-1a
    /// over b"main\0tb3_0", then the splitmix64 finaliser).
    #[test]
    fn scores_are_pinned() {
        let p = PlannerId::new("main").expect("id");
        let r = RobotId::new("tb3_0").expect("id");
        assert_eq!(format!("{:016x}", score(&p, &r)), "3f86a9af8eb833c1");
    }

    #[test]
    fn the_owner_does_not_depend_on_order() {
        let mut ps = planners(5);
        for r in robots(50) {
            let a = owner(&ps, &r).cloned();
            ps.reverse();
            assert_eq!(owner(&ps, &r).cloned(), a);
        }
        assert_eq!(owner(&[], &robots(1)[0]), None);
    }

    #[test]
    fn shares_are_even_and_only_a_leavers_robots_move() {
        let ps = planners(4);
        let rs = robots(4000);
        let mut count = std::collections::BTreeMap::new();
        for r in &rs {
            *count
                .entry(owner(&ps, r).expect("owner").clone())
                .or_insert(0) += 1;
        }
        for (p, n) in &count {
            assert!((850..=1150).contains(n), "{p}: {n} of 4000");
        }
        // p1 goes: only its robots move, and they spread over the other three.
        let rest: Vec<PlannerId> = ps.iter().filter(|p| p.as_str() != "p1").cloned().collect();
        let mut moved = std::collections::BTreeMap::new();
        for r in &rs {
            let before = owner(&ps, r).expect("owner");
            let after = owner(&rest, r).expect("owner");
            if before.as_str() != "p1" {
                assert_eq!(before, after, "{r} moved though its planner stayed");
            } else {
                *moved.entry(after.clone()).or_insert(0) += 1;
            }
        }
        assert_eq!(moved.len(), 3);
        for (p, n) in &moved {
            assert!((250..=420).contains(n), "{p} took {n}");
        }
    }
}
