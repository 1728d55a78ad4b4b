//! World files that name the Waffle or the Waffle Pi: the bodies the simulator checks for
//! contact are their outlines, from the start poses to the physics.

use fleet_sim::geometry::Footprint;
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use std::path::Path;

fn parse(text: &str) -> Result<World, String> {
    World::from_toml(Path::new("w.toml"), text).map_err(|e| e.to_string())
}

/// Two robots side by side, wheel axes `gap_m` apart, and a wall 0.5 m ahead of both.
fn pair(footprint: &str, gap_m: f64) -> String {
    format!(
        r#"
name = "pair"
footprint = "{footprint}"
[[obstacles]]
kind = "rect"
center = [0.55, 0.0]
size = [0.1, 2.0]
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [0.4, 0.0]
[[robots]]
id = "b"
start = [0.0, {gap_m}, 0.0]
goal = [0.4, {gap_m}]
"#
    )
}

#[test]
fn world_files_name_the_waffles() {
    let w = parse(&pair("waffle", 0.4)).expect("valid");
    assert_eq!(w.footprint, Footprint::Waffle);
    let w = parse(&pair("waffle-pi", 0.4)).expect("valid");
    assert_eq!(w.footprint, Footprint::WafflePi);
    // `robot_radius` keeps its meaning, the planner's d_safe and the disc's radius.
    assert_eq!(w.robot_radius_m, 0.105);
    let e = parse(&pair("waffle_pi", 0.4)).expect_err("unknown");
    assert!(
        e.contains("w.toml") && e.contains("waffle_pi") && e.contains("\"waffle-pi\""),
        "{e}"
    );
}

#[test]
fn starts_are_checked_against_the_waffles_outline() {
    // Axes 0.25 m apart: two Burgers are clear (wheel faces 0.072 m apart), two Waffles
    // (0.306 m wide) overlap.
    parse(&pair("burger", 0.25)).expect("Burgers fit");
    for name in ["waffle", "waffle-pi"] {
        let e = parse(&pair(name, 0.25)).expect_err("Waffles overlap");
        assert!(
            e.contains("robots[1] (b)") && e.contains("robot `a`") && e.contains(name),
            "{e}"
        );
    }
}

#[test]
fn a_waffle_touches_the_wall_with_its_camera() {
    // Driving straight at the wall (near side x = 0.5) at 0.2 m/s: contact when the front
    // reaches it, the R200 at 0.073 m ahead of the axis, the Pi camera at 0.0855 m, the
    // Burger's box at 0.038 m.
    for (name, front_m) in [("burger", 0.038), ("waffle", 0.073), ("waffle-pi", 0.0855)] {
        let world = parse(&pair(name, 0.4)).expect("valid");
        let mut sim = Simulator::new(world, 0, 0.001);
        sim.set_command(0, 0.2, 0.0);
        let mut steps = 0;
        while !sim.robots[0].collided && steps < 5000 {
            sim.step();
            steps += 1;
        }
        assert!(sim.robots[0].collided, "{name}");
        let travelled_m = sim.robots[0].pose.x_m;
        assert!(
            (travelled_m - (0.5 - front_m)).abs() < 0.001,
            "{name}: contact after {travelled_m} m"
        );
    }
}
