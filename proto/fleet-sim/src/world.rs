//! World files (DESIGN section 6): obstacles, robots and the LiDAR, in TOML.

use crate::geometry::{rect_vertices, shape_distance_m, Footprint, Shape, Vec2};
use proto::lidar::LidarModel;
use proto::{Pose2, RobotId};
use serde::Deserialize;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// Why a world file was refused. Every variant names the file; item errors name the item
/// (`obstacles[2]`, `robots[0] (tb3_0)`) and the reason.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Syntax { path: PathBuf, reason: String },
    #[error("{path}: {item}: {reason}")]
    Item {
        path: PathBuf,
        item: String,
        reason: String,
    },
}

/// LiDAR settings: the model the robot carries and how its ray cast behaves. The defaults are
/// the TurtleBot3's LDS-01 ([`LidarSettings::for_model`] gives any model's).
#[derive(Clone, Debug, PartialEq)]
pub struct LidarSettings {
    /// Which LiDAR this is: what a beam without a return holds (0.0 on the LDS-01, NaN on the
    /// others) and the window its scans publish ([`Self::published_window_m`]). World files:
    /// `model = "lds-01"` (the default), `"lds-02"` or `"lds-03"`; the model also gives the
    /// defaults of the other keys.
    pub model: LidarModel,
    /// Beams per revolution, evenly spaced from `angle_min`. LDS-01: 360.
    pub beams: usize,
    /// Angle of beam 0 in the sensor frame, radians. Default 0.
    pub angle_min: f64,
    /// The true window, metres: the ray cast returns nothing nearer than `range_min` or
    /// farther than `range_max`. By default the model's rated range (LDS-01 0.12 to 3.5).
    pub range_min: f64,
    pub range_max: f64,
    /// Revolutions per second. LDS-01: 5.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian range noise, metres. Default 0.01.
    pub noise_std: f64,
}

impl LidarSettings {
    /// The settings of `model`: its rated range as the true window, and a fixed beam count
    /// and rate where the real sensor's vary.
    /// - LDS-01: 360 beams at 5 Hz (one reading per degree, `hls_lfcd_lds_driver`).
    /// - LDS-02: 460 beams at 5 Hz: 2300 points a second (ROBOTIS e-manual, appendix_lds_02,
    ///   "Sampling Rate 2.3kHz") over a 5 Hz turn; ld08_driver's scans hold about that many,
    ///   varying with the motor's speed (`tb3-sim` varies it, 455 to 465).
    /// - LDS-03: 400 beams at 10 Hz: 4000 points a second over a 10 Hz turn, 0.9 degrees
    ///   apart (ROBOTIS e-manual, appendix_lds_03).
    pub fn for_model(model: LidarModel) -> Self {
        let (range_min, range_max) = model.rated_range_m();
        let (beams, rate_hz) = match model {
            LidarModel::Lds01 => (360, 5.0),
            LidarModel::Lds02 => (460, 5.0),
            LidarModel::Lds03 => (400, 10.0),
        };
        Self {
            model,
            beams,
            angle_min: 0.0,
            range_min,
            range_max,
            rate_hz,
            noise_std: 0.01,
        }
    }

    /// `(range_min, range_max)` the scans say, metres: the model's driver's published window
    /// ([`LidarModel::published_range_m`]), except that a bound the driver takes from the
    /// sensor's rating (both of the LDS-01's) follows this true window, so that a world that
    /// widens an LDS-01's range publishes what it casts. An LDS-02 world says 0.0 and 100.0
    /// whatever its true window, as ld08_driver does.
    pub fn published_window_m(&self) -> (f64, f64) {
        let (rated_min_m, rated_max_m) = self.model.rated_range_m();
        let (driver_min_m, driver_max_m) = self.model.published_range_m();
        (
            if driver_min_m == rated_min_m {
                self.range_min
            } else {
                driver_min_m
            },
            if driver_max_m == rated_max_m {
                self.range_max
            } else {
                driver_max_m
            },
        )
    }
}

impl Default for LidarSettings {
    fn default() -> Self {
        Self::for_model(LidarModel::Lds01)
    }
}

/// The `[lidar]` table as written: every key optional, the model's value where absent.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct LidarFile {
    model: Option<LidarModel>,
    beams: Option<usize>,
    angle_min: Option<f64>,
    range_min: Option<f64>,
    range_max: Option<f64>,
    rate_hz: Option<f64>,
    noise_std: Option<f64>,
}

impl LidarFile {
    /// The model's settings with the keys the file gives in their place.
    fn settings(self) -> LidarSettings {
        let d = LidarSettings::for_model(self.model.unwrap_or(LidarModel::Lds01));
        LidarSettings {
            beams: self.beams.unwrap_or(d.beams),
            angle_min: self.angle_min.unwrap_or(d.angle_min),
            range_min: self.range_min.unwrap_or(d.range_min),
            range_max: self.range_max.unwrap_or(d.range_max),
            rate_hz: self.rate_hz.unwrap_or(d.rate_hz),
            noise_std: self.noise_std.unwrap_or(d.noise_std),
            ..d
        }
    }
}

/// One obstacle as written in the file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleSpec {
    Rect {
        center: Vec2,
        size: Vec2,
        #[serde(default)]
        yaw: f64,
    },
    Circle {
        center: Vec2,
        radius: f64,
    },
    Polygon {
        points: Vec<Vec2>,
    },
}

impl ObstacleSpec {
    pub fn shape(&self) -> Shape {
        match self {
            ObstacleSpec::Rect { center, size, yaw } => Shape::Polygon {
                vertices: rect_vertices(*center, *size, *yaw),
            },
            ObstacleSpec::Circle { center, radius } => Shape::Circle {
                center: *center,
                radius_m: *radius,
            },
            ObstacleSpec::Polygon { points } => Shape::Polygon {
                vertices: points.clone(),
            },
        }
    }

    fn check(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            ObstacleSpec::Rect { center, size, yaw } => {
                if !finite(center) || !finite(size) || !yaw.is_finite() {
                    return Err("center, size and yaw must be finite".into());
                }
                if size[0] <= 0.0 || size[1] <= 0.0 {
                    return Err(format!("size must be positive, got {size:?}"));
                }
            }
            ObstacleSpec::Circle { center, radius } => {
                if !finite(center) || !radius.is_finite() || *radius <= 0.0 {
                    return Err(format!(
                        "center must be finite and radius positive, got {center:?}, {radius}"
                    ));
                }
            }
            ObstacleSpec::Polygon { points } => {
                if points.len() < 3 {
                    return Err(format!(
                        "a polygon needs at least 3 points, got {}",
                        points.len()
                    ));
                }
                if !points.iter().all(|p| finite(p)) {
                    return Err("points must be finite".into());
                }
            }
        }
        Ok(())
    }
}

/// One robot as written in the file: its id, start `[x, y, theta]` and goal `[x, y]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    pub id: String,
    pub start: [f64; 3],
    pub goal: Vec2,
}

/// What a world is made of, before it is checked ([`World::new`]).
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParts {
    pub name: String,
    pub robot_radius_m: f64,
    pub footprint: Footprint,
    pub lidar: LidarSettings,
    pub obstacles: Vec<ObstacleSpec>,
    pub robots: Vec<RobotSpec>,
}

/// A robot of the world: where it starts and where it should go.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotStart {
    pub id: RobotId,
    pub start: Pose2,
    pub goal: Vec2,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    name: String,
    #[serde(default = "default_robot_radius")]
    robot_radius: f64,
    /// `"burger"` (the default), `"waffle"`, `"waffle-pi"` or `"disc"`.
    footprint: Option<String>,
    #[serde(default)]
    lidar: LidarFile,
    #[serde(default)]
    obstacles: Vec<toml::Value>,
    #[serde(default)]
    robots: Vec<toml::Value>,
}

fn default_robot_radius() -> f64 {
    proto::burger::RADIUS_M
}

/// A validated world.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub name: String,
    /// The robot's radius, metres (TurtleBot3 Burger: 0.105): the paper's controller keeps it
    /// plus its margin (`d_safe`) clear; the default controller keeps the footprint's disc,
    /// which is this radius only with the `disc` footprint.
    pub robot_radius_m: f64,
    /// Every robot's body: what the simulator checks contact with and other robots' LiDARs
    /// see.
    pub footprint: Footprint,
    pub lidar: LidarSettings,
    pub obstacles: Vec<ObstacleSpec>,
    /// The obstacles' true geometry, index for index.
    pub shapes: Vec<Shape>,
    pub robots: Vec<RobotStart>,
}

impl World {
    /// A world file, or, where no file of that name exists, the built-in world of that name
    /// ([`crate::builtin`]: `paper`, `room`, `structured/corridor`). Commands take worlds
    /// through this, so that a name works from any directory.
    pub fn open(spec: &Path) -> Result<Self, WorldError> {
        if !spec.exists() {
            if let Some(text) = spec.to_str().and_then(crate::builtin::world) {
                return Self::from_toml(spec, text);
            }
            return Err(WorldError::Io {
                path: spec.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!(
                        "no such file, and no built-in world of that name (built in: {})",
                        crate::builtin::world_names()
                            .filter(|n| !n.contains('/'))
                            .collect::<Vec<_>>()
                            .join(", ")
                            + if crate::builtin::worlds_in("structured").is_empty() {
                                ""
                            } else {
                                ", structured/<name>"
                            }
                    ),
                ),
            });
        }
        Self::from_file(spec)
    }

    pub fn from_file(path: &Path) -> Result<Self, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(path, &text)
    }

    /// Parses and validates `text`; `path` is only used in messages.
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, WorldError> {
        let file: WorldFile = toml::from_str(text).map_err(|e| WorldError::Syntax {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let item_err = |item: String, reason: String| WorldError::Item {
            path: path.to_path_buf(),
            item,
            reason,
        };
        let footprint = match file.footprint.as_deref().unwrap_or("burger") {
            "burger" => Footprint::Burger,
            "waffle" => Footprint::Waffle,
            "waffle-pi" => Footprint::WafflePi,
            "disc" => Footprint::Disc {
                radius_m: file.robot_radius,
            },
            other => {
                return Err(item_err(
                    "footprint".into(),
                    format!(
                        "unknown footprint `{other}`: expected \"burger\", \"waffle\", \
                         \"waffle-pi\" or \"disc\" (a disc of robot_radius about the wheel axis)"
                    ),
                ))
            }
        };
        let mut obstacles = Vec::with_capacity(file.obstacles.len());
        for (i, value) in file.obstacles.into_iter().enumerate() {
            let spec: ObstacleSpec = value.try_into().map_err(|e: toml::de::Error| {
                item_err(format!("obstacles[{i}]"), e.message().to_string())
            })?;
            obstacles.push(spec);
        }
        let mut robots = Vec::with_capacity(file.robots.len());
        for (i, value) in file.robots.into_iter().enumerate() {
            let spec: RobotSpec = value.try_into().map_err(|e: toml::de::Error| {
                item_err(format!("robots[{i}]"), e.message().to_string())
            })?;
            robots.push(spec);
        }
        Self::assemble(
            path,
            WorldParts {
                name: file.name,
                robot_radius_m: file.robot_radius,
                footprint,
                lidar: file.lidar.settings(),
                obstacles,
                robots,
            },
        )
    }

    /// A world made in code rather than read from a file, checked as a file is; `name`
    /// stands in for the file's path in messages.
    pub fn new(parts: WorldParts) -> Result<Self, WorldError> {
        let name = parts.name.clone();
        Self::assemble(Path::new(&name), parts)
    }

    fn assemble(path: &Path, parts: WorldParts) -> Result<Self, WorldError> {
        let item_err = |item: String, reason: String| WorldError::Item {
            path: path.to_path_buf(),
            item,
            reason,
        };
        let WorldParts {
            name,
            robot_radius_m,
            footprint,
            lidar,
            obstacles,
            robots: specs,
        } = parts;
        if !(robot_radius_m.is_finite() && robot_radius_m > 0.0) {
            return Err(item_err(
                "robot_radius".into(),
                format!("must be positive, got {robot_radius_m}"),
            ));
        }
        check_lidar(&lidar)
            .map_err(|(field, reason)| item_err(format!("lidar.{field}"), reason))?;
        for (i, spec) in obstacles.iter().enumerate() {
            spec.check()
                .map_err(|reason| item_err(format!("obstacles[{i}]"), reason))?;
        }
        let shapes: Vec<Shape> = obstacles.iter().map(ObstacleSpec::shape).collect();

        let mut robots: Vec<RobotStart> = Vec::with_capacity(specs.len());
        // The bodies at the start poses, index for index with `robots`.
        let mut bodies: Vec<Shape> = Vec::with_capacity(specs.len());
        let mut seen = HashSet::new();
        for (i, spec) in specs.into_iter().enumerate() {
            let item = format!("robots[{i}] ({})", spec.id);
            let id =
                RobotId::new(spec.id.clone()).map_err(|e| item_err(item.clone(), e.to_string()))?;
            if !seen.insert(id.clone()) {
                return Err(item_err(item, format!("duplicate robot id `{id}`")));
            }
            if !spec.start.iter().chain(&spec.goal).all(|v| v.is_finite()) {
                return Err(item_err(item, "start and goal must be finite".into()));
            }
            let start = Pose2::new(spec.start[0], spec.start[1], spec.start[2]);
            let body = footprint.body_at(&start);
            if let Some(k) = shapes
                .iter()
                .position(|shape| shape_distance_m(&body, shape) <= 0.0)
            {
                return Err(item_err(
                    item,
                    format!(
                        "starts in contact with obstacles[{k}]: its {} body at the start touches it",
                        footprint.name()
                    ),
                ));
            }
            if let Some(j) = bodies
                .iter()
                .position(|other| shape_distance_m(&body, other) <= 0.0)
            {
                let other = &robots[j].start;
                let axes_m = (other.x_m - start.x_m).hypot(other.y_m - start.y_m);
                return Err(item_err(
                    item,
                    format!(
                        "starts in contact with robot `{}`: their {} bodies at the start touch \
                         ({axes_m:.3} m between the wheel axes)",
                        robots[j].id,
                        footprint.name()
                    ),
                ));
            }
            robots.push(RobotStart {
                id,
                start,
                goal: spec.goal,
            });
            bodies.push(body);
        }
        Ok(World {
            name,
            robot_radius_m,
            footprint,
            lidar,
            obstacles,
            shapes,
            robots,
        })
    }

    /// Index of the robot with `id`.
    pub fn robot_index(&self, id: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.id.as_str() == id)
    }
}

fn check_lidar(l: &LidarSettings) -> Result<(), (&'static str, String)> {
    if l.beams == 0 || l.beams > 100_000 {
        return Err(("beams", format!("must be in 1..=100000, got {}", l.beams)));
    }
    if !l.angle_min.is_finite() {
        return Err(("angle_min", "must be finite".into()));
    }
    if !(l.range_min.is_finite() && l.range_min >= 0.0) {
        return Err(("range_min", format!("must be >= 0, got {}", l.range_min)));
    }
    if !(l.range_max.is_finite() && l.range_max > l.range_min) {
        return Err((
            "range_max",
            format!("must be finite and above range_min, got {}", l.range_max),
        ));
    }
    if !(l.rate_hz.is_finite() && l.rate_hz > 0.0) {
        return Err(("rate_hz", format!("must be positive, got {}", l.rate_hz)));
    }
    if !(l.noise_std.is_finite() && l.noise_std >= 0.0) {
        return Err(("noise_std", format!("must be >= 0, got {}", l.noise_std)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<World, WorldError> {
        World::from_toml(Path::new("w.toml"), text)
    }

    const GOOD: &str = r#"
name = "t"
[[obstacles]]
kind = "rect"
center = [1.0, 0.0]
size = [0.2, 0.2]
[[obstacles]]
kind = "circle"
center = [0.0, 1.0]
radius = 0.1
[[obstacles]]
kind = "polygon"
points = [[2.0, 2.0], [2.5, 2.0], [2.2, 2.4]]
[[robots]]
id = "tb3_0"
start = [0.0, 0.0, 0.0]
goal = [-1.2, 1.2]
"#;

    #[test]
    fn parses_every_kind_with_lds01_defaults() {
        let w = parse(GOOD).expect("valid");
        assert_eq!(w.obstacles.len(), 3);
        assert_eq!(w.lidar, LidarSettings::default());
        assert_eq!(w.robot_radius_m, 0.105);
        assert_eq!(w.robots[0].id.as_str(), "tb3_0");
    }

    fn refused(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("should be refused:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn refuses_bad_worlds_naming_file_item_and_reason() {
        let e = refused(&GOOD.replace("kind = \"circle\"", "kind = \"hexagon\""));
        assert!(
            e.contains("w.toml") && e.contains("obstacles[1]") && e.contains("hexagon"),
            "{e}"
        );

        let e = refused(&GOOD.replace(
            "[[2.0, 2.0], [2.5, 2.0], [2.2, 2.4]]",
            "[[2.0, 2.0], [2.5, 2.0]]",
        ));
        assert!(
            e.contains("obstacles[2]") && e.contains("at least 3 points"),
            "{e}"
        );

        let e = refused(&GOOD.replace("start = [0.0, 0.0, 0.0]", "start = [1.0, 0.05, 0.0]"));
        assert!(
            e.contains("robots[0] (tb3_0)") && e.contains("obstacles[0]"),
            "{e}"
        );

        let dup = format!(
            "{GOOD}\n[[robots]]\nid = \"tb3_0\"\nstart = [3.0, 3.0, 0.0]\ngoal = [0.0, 0.0]\n"
        );
        let e = refused(&dup);
        assert!(
            e.contains("robots[1] (tb3_0)") && e.contains("duplicate"),
            "{e}"
        );

        let e = refused(&GOOD.replace("name = \"t\"", "name = \"t\"\n[lidar]\nbeams = 0"));
        assert!(e.contains("lidar.beams"), "{e}");

        let e = refused(&GOOD.replace("size = [0.2, 0.2]", "size = [0.2, -0.2]"));
        assert!(e.contains("obstacles[0]") && e.contains("size"), "{e}");

        let e = refused("name = 3");
        assert!(e.contains("w.toml"), "{e}");

        let e = refused(&format!("footprint = \"square\"\n{GOOD}"));
        assert!(
            e.contains("w.toml") && e.contains("footprint") && e.contains("square"),
            "{e}"
        );
    }

    #[test]
    fn the_footprint_is_the_burger_unless_the_file_asks_for_the_disc() {
        assert_eq!(parse(GOOD).expect("valid").footprint, Footprint::Burger);
        let w = parse(&format!("footprint = \"burger\"\n{GOOD}")).expect("valid");
        assert_eq!(w.footprint, Footprint::Burger);
        let w = parse(&format!(
            "footprint = \"disc\"\nrobot_radius = 0.12\n{GOOD}"
        ))
        .expect("valid");
        assert_eq!(w.footprint, Footprint::Disc { radius_m: 0.12 });
        assert_eq!(w.robot_radius_m, 0.12);
    }

    #[test]
    fn the_lidar_model_sets_the_defaults_and_explicit_keys_override_them() {
        let with_lidar =
            |table: &str| GOOD.replace("name = \"t\"", &format!("name = \"t\"\n[lidar]\n{table}"));
        let w = parse(&with_lidar("model = \"lds-01\"")).expect("valid");
        assert_eq!(w.lidar, LidarSettings::default());
        let w = parse(&with_lidar("model = \"lds-02\"")).expect("valid");
        assert_eq!(w.lidar, LidarSettings::for_model(LidarModel::Lds02));
        assert_eq!(
            (
                w.lidar.beams,
                w.lidar.range_min,
                w.lidar.range_max,
                w.lidar.rate_hz
            ),
            (460, 0.16, 8.0, 5.0)
        );
        assert_eq!(w.lidar.published_window_m(), (0.0, 100.0));
        let w = parse(&with_lidar("model = \"lds03\"")).expect("the flag spelling too");
        assert_eq!(w.lidar.model, LidarModel::Lds03);
        assert_eq!((w.lidar.beams, w.lidar.rate_hz), (400, 10.0));
        assert_eq!((w.lidar.range_min, w.lidar.range_max), (0.05, 12.0));

        let w = parse(&with_lidar(
            "model = \"lds-02\"\nbeams = 720\nrange_min = 0.2\nrange_max = 6.0\nnoise_std = 0.0",
        ))
        .expect("valid");
        assert_eq!(w.lidar.model, LidarModel::Lds02);
        assert_eq!(
            (
                w.lidar.beams,
                w.lidar.range_min,
                w.lidar.range_max,
                w.lidar.noise_std
            ),
            (720, 0.2, 6.0, 0.0)
        );
        assert_eq!(w.lidar.published_window_m(), (0.0, 100.0));
        // Keys without a model are the LDS-01's, as before models existed.
        let w = parse(&with_lidar("range_max = 8.0")).expect("valid");
        assert_eq!(w.lidar.model, LidarModel::Lds01);
        assert_eq!(w.lidar.published_window_m(), (0.12, 8.0));

        let e = refused(&with_lidar("model = \"ld19\""));
        assert!(
            e.contains("w.toml") && e.contains("ld19") && e.contains("lds-02"),
            "{e}"
        );
        let e = refused(&with_lidar("model = \"lds-02\"\nrange_max = 0.1"));
        assert!(e.contains("lidar.range_max"), "{e}");
        let e = refused(&with_lidar("modle = \"lds-02\""));
        assert!(e.contains("modle"), "{e}");
    }

    const SIDE_BY_SIDE: &str = r#"
name = "pair"
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
[[robots]]
id = "b"
start = [0.0, 0.2, 0.0]
goal = [2.0, 0.2]
"#;

    #[test]
    fn starts_are_checked_against_the_footprint() {
        // Axes 0.2 m apart: the Burgers' wheels are 0.022 m apart, the discs overlap.
        parse(SIDE_BY_SIDE).expect("Burgers side by side 0.2 m apart are clear");
        let e = refused(&format!("footprint = \"disc\"\n{SIDE_BY_SIDE}"));
        assert!(
            e.contains("robots[1] (b)") && e.contains("robot `a`") && e.contains("disc"),
            "{e}"
        );
        // At 0.17 m the wheels overlap.
        let e = refused(&SIDE_BY_SIDE.replace("[0.0, 0.2, 0.0]", "[0.0, 0.17, 0.0]"));
        assert!(
            e.contains("robots[1] (b)") && e.contains("robot `a`") && e.contains("burger"),
            "{e}"
        );

        // A post behind-left of `a` reaching into its body box (y = 0.065 < 0.070) but
        // 0.00624 m clear of the disc.
        let post = format!(
            "{SIDE_BY_SIDE}[[obstacles]]\nkind = \"circle\"\ncenter = [-0.1, 0.085]\nradius = 0.02\n"
        )
        .replace("[0.0, 0.2, 0.0]", "[0.0, 1.0, 0.0]");
        let e = refused(&post);
        assert!(
            e.contains("robots[0] (a)") && e.contains("obstacles[0]"),
            "{e}"
        );
        parse(&format!("footprint = \"disc\"\n{post}")).expect("the disc misses the post");
    }
}
