//! Spring geometry from a preset: the wire's centreline along a helix with closed end turns
//! (pitch ramping down to the wire diameter) and ground ends (the tube clipped by the two end
//! planes, leaving flat annular faces).
//!
//! Local frame of a spring: origin at the axis midpoint, z along the axis; the spring occupies
//! `|z| <= free_length / 2`.

use super::{EndType, SpringSpec};
use nalgebra::{Point3, Vector3};

/// The wire centreline as a polyline, with its tangents, in the spring's local frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Centreline {
    /// Points along the wire's centre, mm.
    pub points: Vec<Point3<f64>>,
    /// Unit tangents at the points.
    pub tangents: Vec<Vector3<f64>>,
    /// Wire radius, mm.
    pub wire_radius_mm: f64,
    /// Half the free length: the end planes are at `z = +-half_length_mm`.
    pub half_length_mm: f64,
    /// Whether the ends are ground flat (the tube is clipped by the end planes).
    pub ground: bool,
    /// Total number of turns of the helix.
    pub turns: f64,
}

impl Centreline {
    /// Builds the centreline of `spec` with `segments_per_turn` straight pieces per turn.
    #[must_use]
    pub fn new(spec: &SpringSpec, segments_per_turn: usize) -> Self {
        let d = spec.wire_diameter_mm;
        let half = 0.5 * spec.free_length_mm;
        let ground = spec.end_type == EndType::ClosedGround;
        let profile = spec.wire_profile(segments_per_turn);
        let turns = profile.turns;
        let n = profile.heights_mm.len() - 1;
        let du = turns / n as f64;
        let radius = spec.coil_radius_mm();
        // A left-hand helix is the right-hand one mirrored in the x-z plane.
        let hand = spec.hand.sign();
        let scale = profile.pitch_scale;
        let mut points = Vec::with_capacity(n + 1);
        let mut tangents = Vec::with_capacity(n + 1);
        for (i, zi) in profile.heights_mm.iter().enumerate() {
            let angle = std::f64::consts::TAU * i as f64 * du;
            let (s, c) = angle.sin_cos();
            points.push(Point3::new(radius * c, hand * radius * s, *zi));
            let u_here = (i as f64 * du).clamp(0.0, turns);
            let dz = spec.pitch_at_mm(u_here, turns) * scale / std::f64::consts::TAU;
            tangents.push(Vector3::new(-radius * s, hand * radius * c, dz).normalize());
        }
        Self {
            points,
            tangents,
            wire_radius_mm: 0.5 * d,
            half_length_mm: half,
            ground,
            turns,
        }
    }

    /// Number of straight pieces.
    #[must_use]
    pub fn segments(&self) -> usize {
        self.points.len().saturating_sub(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_spring_fills_its_length_with_closed_ends() {
        let spec = SpringSpec::paper();
        let line = Centreline::new(&spec, 24);
        let zmin = line.points.iter().map(|p| p.z).fold(f64::MAX, f64::min);
        let zmax = line.points.iter().map(|p| p.z).fold(f64::MIN, f64::max);
        // The ground ends are cut: the centreline starts a quarter wire beyond the end planes.
        assert!(
            (zmin + 17.0 + 0.5).abs() < 1e-9 && (zmax - 17.0 - 0.5).abs() < 1e-9,
            "{zmin} {zmax}"
        );
        assert!(line.turns > 7.0 && line.turns < 9.0, "{}", line.turns);
        // Every point lies on the helix radius.
        assert!(
            line.points
                .iter()
                .all(|p| (p.x.hypot(p.y) - 8.0).abs() < 1e-9)
        );
        // Closed ends: consecutive turns at the ends touch (pitch = wire diameter), the middle is
        // at the pitch.
        let per_turn = 24;
        let dz_end = line.points[per_turn / 2].z - line.points[0].z;
        let mid = line.points.len() / 2;
        let dz_mid = line.points[mid + per_turn / 2].z - line.points[mid - per_turn / 2].z;
        assert!(dz_end < 1.2 * 2.0, "end pitch {dz_end}");
        assert!((dz_mid - 5.0).abs() < 0.3, "middle pitch {dz_mid}");
        // Neighbouring turns never overlap: wire centres a full turn apart are at least d apart.
        for i in 0..line.points.len() - per_turn {
            let gap = line.points[i + per_turn].z - line.points[i].z;
            assert!(gap >= 1.9, "turns overlap at {i}: {gap}");
        }
    }
}
