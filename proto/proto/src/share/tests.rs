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
