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
mod tests;
