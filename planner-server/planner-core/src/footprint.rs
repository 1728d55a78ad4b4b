//! The robot's size as a settings file names it ([`FootprintSpec`]), and the one disc the
//! clearance controller keeps clear ([`FootprintSpec::disc`], which becomes
//! `SafetySettings::footprint_offset_m` and `footprint_radius_m`).
//!
//! # Forms
//!
//! In TOML, `footprint =` one of:
//!
//! - a TurtleBot3 model: `"burger"`, `"waffle"` or `"waffle-pi"`, whose outlines are ROBOTIS's
//!   collision geometry ([`proto::burger::OUTLINE_IN_ROBOT`], [`proto::waffle`]);
//! - a disc, `{ radius_m = 0.25, offset_m = 0.0 }`: `offset_m` is where its centre sits ahead
//!   of the wheel axis (negative: behind), 0 when left out;
//! - a polygon, `{ polygon = [[x, y], ...] }`: the outline in the robot frame (wheel axis at
//!   the origin, x forward, y to the left), metres, at least three vertices.
//!
//! # The disc of an outline
//!
//! The controller's footprint is a disc whose centre is on the robot's x axis (the centre's
//! velocity is then `v` along the heading plus `offset * omega` across it). For an outline
//! that is the disc about `(c, 0)` of radius `max_i |v_i - (c, 0)|`, with `c` minimising that
//! radius: the squared distance to each vertex is a parabola in `c`, their maximum is strictly
//! convex, and its minimum lies between the smallest and largest vertex `x`. A disc holds a
//! polygon exactly when it holds its vertices, so concave outlines need nothing more.
//!
//! The minimum is found by golden-section search to well under a micrometre, then written
//! as settings are: the centre to the nearest 0.1 mm and the radius, measured from that
//! centre, rounded up to the next 0.1 mm, so that the disc still covers every vertex and the
//! Burger's comes out as `SafetySettings::default()`'s `-0.0233` and `0.1054` exactly
//! (tested). A named disc is taken as written.

use crate::safety::SafetySettings;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use std::fmt;

/// Why a footprint was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FootprintError {
    #[error("unknown footprint `{name}`: expected \"burger\", \"waffle\" or \"waffle-pi\", a disc {{ radius_m = ..., offset_m = ... }} or {{ polygon = [[x, y], ...] }}")]
    UnknownName { name: String },
    #[error("a footprint polygon needs at least 3 vertices, got {count}")]
    TooFewVertices { count: usize },
    #[error("footprint polygon vertex {index} is [{x}, {y}]: every coordinate must be finite (metres, robot frame)")]
    NonFiniteVertex { index: usize, x: f64, y: f64 },
    #[error("footprint disc `radius_m` must be a positive number of metres, got {value}")]
    BadRadius { value: f64 },
    #[error("footprint disc `offset_m` must be a finite number of metres, got {value}")]
    BadOffset { value: f64 },
    #[error("the footprint's disc (centre {offset_m} m ahead of the wheel axis, radius {radius_m} m) does not hold the wheel axis: the controller needs the axis inside its footprint; check the signs of the outline's x (forward) coordinates")]
    AxisOutside { offset_m: f64, radius_m: f64 },
}

/// A robot's size: a TurtleBot3 model, a disc, or an outline ([module docs](self)).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum FootprintSpec {
    /// The TurtleBot3 Burger, [`proto::burger::OUTLINE_IN_ROBOT`]: the default everywhere.
    #[default]
    Burger,
    /// The TurtleBot3 Waffle, [`proto::waffle::OUTLINE_IN_ROBOT`].
    Waffle,
    /// The TurtleBot3 Waffle Pi, [`proto::waffle::PI_OUTLINE_IN_ROBOT`].
    WafflePi,
    /// A disc of `radius_m` whose centre sits `offset_m` ahead of the wheel axis (negative:
    /// behind), m.
    Disc { offset_m: f64, radius_m: f64 },
    /// An outline in the robot frame (x forward from the wheel axis, y left), m, in order
    /// (either orientation). Made by [`FootprintSpec::polygon`] or from a settings file, which
    /// check it.
    Polygon { vertices: Vec<[f64; 2]> },
}

/// The names a settings file gives the TurtleBot3 models, with their footprints.
const PRESETS: [(&str, FootprintSpec); 3] = [
    ("burger", FootprintSpec::Burger),
    ("waffle", FootprintSpec::Waffle),
    ("waffle-pi", FootprintSpec::WafflePi),
];

/// Settings are written to 0.1 mm: the disc of an outline is rounded outward to it. Steps
/// per metre, so that `k / STEPS` is the double nearest the decimal (`-233 / 1e4` is
/// `-0.0233`, where `-233 * 1e-4` need not be).
const DISC_STEPS_PER_M: f64 = 10_000.0;

impl FootprintSpec {
    /// The TurtleBot3 model called `name` (`burger`, `waffle`, `waffle-pi`).
    pub fn from_name(name: &str) -> Result<Self, FootprintError> {
        PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, spec)| spec.clone())
            .ok_or_else(|| FootprintError::UnknownName { name: name.into() })
    }

    /// A polygon footprint, checked ([`FootprintSpec::validate`]).
    pub fn polygon(vertices: Vec<[f64; 2]>) -> Result<Self, FootprintError> {
        let spec = FootprintSpec::Polygon { vertices };
        spec.validate()?;
        Ok(spec)
    }

    /// The outline, for the models and polygons; `None` for a disc.
    pub fn outline(&self) -> Option<&[[f64; 2]]> {
        match self {
            FootprintSpec::Burger => Some(&proto::burger::OUTLINE_IN_ROBOT),
            FootprintSpec::Waffle => Some(&proto::waffle::OUTLINE_IN_ROBOT),
            FootprintSpec::WafflePi => Some(&proto::waffle::PI_OUTLINE_IN_ROBOT),
            FootprintSpec::Polygon { vertices } => Some(vertices),
            FootprintSpec::Disc { .. } => None,
        }
    }

    /// Refuses a polygon of fewer than three vertices or with a non-finite one, a disc whose
    /// radius is not positive or offset not finite, and a footprint whose disc does not hold
    /// the wheel axis (as `SafetySettings::validate` does).
    pub fn validate(&self) -> Result<(), FootprintError> {
        match self {
            FootprintSpec::Polygon { vertices } => {
                if vertices.len() < 3 {
                    return Err(FootprintError::TooFewVertices {
                        count: vertices.len(),
                    });
                }
                if let Some((index, &[x, y])) = vertices
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !(v[0].is_finite() && v[1].is_finite()))
                {
                    return Err(FootprintError::NonFiniteVertex { index, x, y });
                }
            }
            FootprintSpec::Disc { offset_m, radius_m } => {
                if proto::positive("radius_m", *radius_m).is_err() {
                    return Err(FootprintError::BadRadius { value: *radius_m });
                }
                if !offset_m.is_finite() {
                    return Err(FootprintError::BadOffset { value: *offset_m });
                }
            }
            FootprintSpec::Burger | FootprintSpec::Waffle | FootprintSpec::WafflePi => {}
        }
        let (offset_m, radius_m) = self.disc();
        if offset_m.abs() >= radius_m {
            return Err(FootprintError::AxisOutside { offset_m, radius_m });
        }
        Ok(())
    }

    /// The controller's disc, `(offset_m, radius_m)`: for an outline the smallest disc with
    /// its centre on the x axis that covers it, centre to the nearest 0.1 mm and radius
    /// rounded up to cover from there ([module docs](self)); a disc as named. Meaningful for
    /// a valid footprint ([`FootprintSpec::validate`]).
    pub fn disc(&self) -> (f64, f64) {
        match self {
            FootprintSpec::Disc { offset_m, radius_m } => (*offset_m, *radius_m),
            _ => {
                let outline = self.outline().unwrap_or(&[]);
                let (centre_m, _) = smallest_disc_on_axis(outline);
                let offset_m = (centre_m * DISC_STEPS_PER_M).round() / DISC_STEPS_PER_M;
                let reach_m = farthest_m(outline, offset_m);
                // Up to the step, and one more should the division have rounded below.
                let steps = (reach_m * DISC_STEPS_PER_M).ceil();
                let mut radius_m = steps / DISC_STEPS_PER_M;
                if radius_m < reach_m {
                    radius_m = (steps + 1.0) / DISC_STEPS_PER_M;
                }
                (offset_m, radius_m)
            }
        }
    }

    /// `safety` with this footprint's disc as its `footprint_offset_m` and
    /// `footprint_radius_m`.
    pub fn applied_to(&self, safety: SafetySettings) -> SafetySettings {
        let (footprint_offset_m, footprint_radius_m) = self.disc();
        SafetySettings {
            footprint_offset_m,
            footprint_radius_m,
            ..safety
        }
    }
}

impl fmt::Display for FootprintSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FootprintSpec::Burger => f.write_str("burger"),
            FootprintSpec::Waffle => f.write_str("waffle"),
            FootprintSpec::WafflePi => f.write_str("waffle-pi"),
            FootprintSpec::Disc { offset_m, radius_m } => {
                write!(f, "disc of {radius_m} m, {offset_m} m ahead of the axis")
            }
            FootprintSpec::Polygon { vertices } => {
                write!(f, "polygon of {} vertices", vertices.len())
            }
        }
    }
}

/// The farthest vertex of `outline` from `(centre_m, 0)`, m (0 for no vertex).
fn farthest_m(outline: &[[f64; 2]], centre_m: f64) -> f64 {
    outline
        .iter()
        .map(|v| (v[0] - centre_m).hypot(v[1]))
        .fold(0.0, f64::max)
}

/// The smallest disc with its centre on the x axis holding every point of `outline`:
/// `(centre x, radius)`, m. The radius is a unimodal function of the centre (the square root
/// of the maximum of the parabolas `(c - x_i)^2 + y_i^2`, which is strictly convex), smallest
/// between the extreme `x`: a golden-section search narrows that interval below 1e-12 m.
fn smallest_disc_on_axis(outline: &[[f64; 2]]) -> (f64, f64) {
    if outline.is_empty() {
        return (0.0, 0.0);
    }
    let (mut low_m, mut high_m) = outline
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v[0]), hi.max(v[0]))
        });
    // 1 / golden ratio: each step keeps this share of the interval.
    let keep = (5f64.sqrt() - 1.0) / 2.0;
    let mut a = high_m - keep * (high_m - low_m);
    let mut b = low_m + keep * (high_m - low_m);
    let (mut fa, mut fb) = (farthest_m(outline, a), farthest_m(outline, b));
    // 0.618^100 of a metre is far below a double's resolution of the interval.
    for _ in 0..100 {
        if high_m - low_m < 1e-12 {
            break;
        }
        if fa <= fb {
            high_m = b;
            (b, fb) = (a, fa);
            a = high_m - keep * (high_m - low_m);
            fa = farthest_m(outline, a);
        } else {
            low_m = a;
            (a, fa) = (b, fb);
            b = low_m + keep * (high_m - low_m);
            fb = farthest_m(outline, b);
        }
    }
    let centre_m = 0.5 * (low_m + high_m);
    (centre_m, farthest_m(outline, centre_m))
}

impl<'de> serde::Deserialize<'de> for FootprintSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(SpecVisitor)
    }
}

/// Reads the three forms: a model's name, a disc table, a polygon table; then checks them.
struct SpecVisitor;

impl<'de> Visitor<'de> for SpecVisitor {
    type Value = FootprintSpec;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(
            "a footprint: \"burger\", \"waffle\" or \"waffle-pi\", a disc { radius_m = ..., offset_m = ... } or { polygon = [[x, y], ...] }",
        )
    }

    fn visit_str<E: de::Error>(self, name: &str) -> Result<FootprintSpec, E> {
        FootprintSpec::from_name(name).map_err(E::custom)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FootprintSpec, A::Error> {
        const FIELDS: &[&str] = &["radius_m", "offset_m", "polygon"];
        let mut radius_m: Option<f64> = None;
        let mut offset_m: Option<f64> = None;
        let mut polygon: Option<Vec<[f64; 2]>> = None;
        while let Some(key) = map.next_key::<String>()? {
            let duplicate = match key.as_str() {
                "radius_m" => radius_m.replace(map.next_value()?).is_some(),
                "offset_m" => offset_m.replace(map.next_value()?).is_some(),
                "polygon" => polygon.replace(map.next_value()?).is_some(),
                other => return Err(de::Error::unknown_field(other, FIELDS)),
            };
            if duplicate {
                return Err(de::Error::custom(format!(
                    "footprint key `{key}` given twice"
                )));
            }
        }
        let spec = match (polygon, radius_m, offset_m) {
            (Some(vertices), None, None) => FootprintSpec::Polygon { vertices },
            (Some(_), _, _) => {
                return Err(de::Error::custom(
                    "a footprint is a disc { radius_m, offset_m } or a { polygon }, not both",
                ))
            }
            (None, Some(radius_m), offset_m) => FootprintSpec::Disc {
                offset_m: offset_m.unwrap_or(0.0),
                radius_m,
            },
            (None, None, _) => {
                return Err(de::Error::custom(
                    "a footprint table needs `radius_m` (a disc, with `offset_m` ahead of the wheel axis) or `polygon` (the outline's [x, y] vertices)",
                ))
            }
        };
        spec.validate().map_err(de::Error::custom)?;
        Ok(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, serde::Deserialize)]
    struct File {
        footprint: FootprintSpec,
    }

    fn parse(text: &str) -> Result<FootprintSpec, String> {
        toml::from_str::<File>(text)
            .map(|f| f.footprint)
            .map_err(|e| e.to_string())
    }

    fn refused(text: &str) -> String {
        match parse(text) {
            Ok(spec) => panic!("{text} should be refused, got {spec:?}"),
            Err(e) => e,
        }
    }

    fn covers(spec: &FootprintSpec) -> bool {
        let (offset_m, radius_m) = spec.disc();
        spec.outline()
            .unwrap_or(&[])
            .iter()
            .all(|v| (v[0] - offset_m).hypot(v[1]) <= radius_m)
    }

    #[test]
    fn the_burgers_disc_is_the_default_footprint() {
        let (offset_m, radius_m) = FootprintSpec::Burger.disc();
        assert!((offset_m + 0.0233).abs() < 5e-4, "{offset_m}");
        assert!((radius_m - 0.1054).abs() < 5e-4, "{radius_m}");
        // Exactly, so that naming the Burger plans as the defaults do.
        let d = SafetySettings::default();
        assert_eq!(
            (offset_m, radius_m),
            (d.footprint_offset_m, d.footprint_radius_m)
        );
        assert!(covers(&FootprintSpec::Burger));
        // Unrounded: the rear corners and the wheels' outer corners are on the circle.
        let (centre_m, exact_m) = smallest_disc_on_axis(&proto::burger::OUTLINE_IN_ROBOT);
        assert!((centre_m + 0.023311).abs() < 1e-6, "{centre_m}");
        assert!((exact_m - 0.105318).abs() < 1e-6, "{exact_m}");
    }

    #[test]
    fn the_waffles_disc_is_the_body_box_circumscribed() {
        for spec in [FootprintSpec::Waffle, FootprintSpec::WafflePi] {
            let (offset_m, radius_m) = spec.disc();
            assert_eq!(offset_m, -0.064, "{spec}");
            assert!((radius_m - 0.1881).abs() < 1e-12, "{spec}: {radius_m}");
            assert!(covers(&spec), "{spec}");
            let (centre_m, exact_m) = smallest_disc_on_axis(spec.outline().expect("outline"));
            assert!((centre_m + 0.064).abs() < 1e-9, "{spec}: {centre_m}");
            assert!(
                (exact_m - 0.133 * 2f64.sqrt()).abs() < 1e-9,
                "{spec}: {exact_m}"
            );
            spec.validate().expect("valid");
        }
    }

    #[test]
    fn applied_to_sets_only_the_footprint() {
        let s = FootprintSpec::Waffle.applied_to(SafetySettings::default());
        assert_eq!(
            (s.footprint_offset_m, s.footprint_radius_m),
            (-0.064, 0.1881)
        );
        assert_eq!(
            SafetySettings {
                footprint_offset_m: -0.0233,
                footprint_radius_m: 0.1054,
                ..s
            },
            SafetySettings::default()
        );
        s.validate().expect("a Waffle's settings are valid");
    }

    #[test]
    fn every_form_reads_from_toml() {
        assert_eq!(
            parse("footprint = \"burger\"").expect("valid"),
            FootprintSpec::Burger
        );
        assert_eq!(
            parse("footprint = \"waffle\"").expect("valid"),
            FootprintSpec::Waffle
        );
        assert_eq!(
            parse("footprint = \"waffle-pi\"").expect("valid"),
            FootprintSpec::WafflePi
        );
        let disc = parse("footprint = { radius_m = 0.25, offset_m = -0.05 }").expect("valid");
        assert_eq!(
            disc,
            FootprintSpec::Disc {
                offset_m: -0.05,
                radius_m: 0.25
            }
        );
        assert_eq!(disc.disc(), (-0.05, 0.25));
        assert_eq!(
            parse("footprint = { radius_m = 0.25 }")
                .expect("valid")
                .disc(),
            (0.0, 0.25)
        );
        let square =
            parse("[footprint]\npolygon = [[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]]\n")
                .expect("valid");
        assert_eq!(square.outline().map(<[_]>::len), Some(4));
        // A square about the axis: centre 0, radius its half-diagonal, rounded up to 0.1 mm.
        assert_eq!(square.disc(), (0.0, 0.1415));
        assert!(covers(&square));
    }

    #[test]
    fn bad_footprints_are_refused_naming_what_is_wrong() {
        let e = refused("footprint = \"waffle_pi\"");
        assert!(e.contains("waffle_pi") && e.contains("waffle-pi"), "{e}");
        let e = refused("footprint = { polygon = [[0.1, 0.0], [-0.1, 0.1]] }");
        assert!(e.contains("at least 3 vertices, got 2"), "{e}");
        let e = refused("footprint = { polygon = [[0.1, 0.0], [-0.1, 0.1], [-0.1, nan]] }");
        assert!(e.contains("vertex 2") && e.contains("finite"), "{e}");
        let e = refused("footprint = { polygon = [[0.1, 0.0], [-0.1, 0.1], [-0.1, inf]] }");
        assert!(e.contains("vertex 2"), "{e}");
        let e = refused("footprint = { radius_m = -0.2 }");
        assert!(e.contains("radius_m") && e.contains("-0.2"), "{e}");
        let e = refused("footprint = { radius_m = 0.2, offset_m = 0.3 }");
        assert!(e.contains("wheel axis"), "{e}");
        let e = refused("footprint = { radius = 0.2 }");
        assert!(e.contains("radius") && e.contains("radius_m"), "{e}");
        let e = refused(
            "footprint = { radius_m = 0.2, polygon = [[0.1, 0.0], [-0.1, 0.1], [-0.1, -0.1]] }",
        );
        assert!(e.contains("not both"), "{e}");
        let e = refused("footprint = { offset_m = 0.1 }");
        assert!(e.contains("radius_m"), "{e}");
        // An outline wholly ahead of the axis: its disc does not hold the axis.
        let e =
            refused("footprint = { polygon = [[0.5, 0.1], [0.3, 0.1], [0.3, -0.1], [0.5, -0.1]] }");
        assert!(e.contains("wheel axis"), "{e}");
        assert_eq!(
            FootprintSpec::polygon(vec![[0.1, 0.0], [0.0, 0.1]]),
            Err(FootprintError::TooFewVertices { count: 2 })
        );
    }

    /// The radius of the best centre among `steps + 1` evenly spaced on `[low, high]`.
    fn scanned_radius_m(outline: &[[f64; 2]], low_m: f64, high_m: f64, steps: usize) -> f64 {
        (0..=steps)
            .map(|k| farthest_m(outline, low_m + (high_m - low_m) * k as f64 / steps as f64))
            .fold(f64::INFINITY, f64::min)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(300)))]

        /// Against a scan of 20001 centres on the x axis, past the vertices on both sides: the
        /// search is never worse than the best scanned centre and better by at most the
        /// scan's spacing (the radius changes by at most the centre's move); `disc()` covers
        /// every vertex and is at most 0.15 mm larger (its rounding).
        #[test]
        fn the_disc_matches_a_fine_scan_of_centres(
            vertices in prop::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 3..12),
        ) {
            let outline: Vec<[f64; 2]> = vertices.iter().map(|&(x, y)| [x, y]).collect();
            let (low_m, high_m) = (-0.6, 0.6);
            let steps = 20_000;
            let spacing_m = (high_m - low_m) / steps as f64;
            let scanned_m = scanned_radius_m(&outline, low_m, high_m, steps);
            let (centre_m, exact_m) = smallest_disc_on_axis(&outline);
            prop_assert!((exact_m - farthest_m(&outline, centre_m)).abs() < 1e-15);
            prop_assert!(exact_m <= scanned_m + 1e-12, "search {exact_m} scan {scanned_m}");
            prop_assert!(exact_m >= scanned_m - spacing_m, "search {exact_m} scan {scanned_m}");
            let spec = FootprintSpec::Polygon { vertices: outline.clone() };
            let (offset_m, radius_m) = spec.disc();
            prop_assert!(covers(&spec));
            let step_m = 1.0 / DISC_STEPS_PER_M;
            prop_assert!((offset_m - centre_m).abs() <= 0.5 * step_m + 1e-12);
            prop_assert!(radius_m >= exact_m && radius_m <= exact_m + 1.5 * step_m + 1e-12,
                "disc {radius_m} exact {exact_m}");
        }
    }
}
