//! The wire of a spring as solid pieces: a capsule of the wire radius around every straight piece
//! of the centreline, cut by the two end planes where the ends are ground. This is the solid the
//! renderer draws (its tube is clipped to `|z| <= half_length`), so the physics colliders are
//! built from it and the clearance between settled springs is measured on it.
//!
//! All coordinates in the spring's local frame (see [`crate::spring::Centreline`]), millimetres.

use super::render::SpringPose;
use crate::geom::{point_segment, segment_segment};
use crate::spring::{Centreline, SpringSpec};
use nalgebra::{Point3, Rotation3, Vector3};

/// One straight piece of the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Start of the piece's centreline.
    pub a: Point3<f64>,
    /// End of the piece's centreline.
    pub b: Point3<f64>,
    /// Whether the capsule reaches beyond an end plane and is cut there (ground ends only).
    pub cut: bool,
}

/// The wire of one spring as pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct Wire {
    /// The pieces along the helix.
    pub pieces: Vec<Piece>,
    /// Wire radius, mm.
    pub radius_mm: f64,
    /// The end planes are at `z = +-half_length_mm`.
    pub half_length_mm: f64,
}

impl Wire {
    /// The wire of `spec` with `segments_per_turn` pieces per turn (the renderer's polyline when
    /// given the cell's `render.segments_per_turn`).
    #[must_use]
    pub fn new(spec: &SpringSpec, segments_per_turn: usize) -> Self {
        let line = Centreline::new(spec, segments_per_turn);
        let r = line.wire_radius_mm;
        let half = line.half_length_mm;
        let pieces = line
            .points
            .windows(2)
            .map(|w| Piece {
                a: w[0],
                b: w[1],
                cut: line.ground && w[0].z.abs().max(w[1].z.abs()) + r > half,
            })
            .collect();
        Self {
            pieces,
            radius_mm: r,
            half_length_mm: half,
        }
    }

    /// Signed distance from `p` to piece `i`: exact inside the piece (negative), a lower bound
    /// outside.
    #[must_use]
    pub fn signed_distance(&self, i: usize, p: &Point3<f64>) -> f64 {
        let piece = &self.pieces[i];
        let d = point_segment(p, &piece.a, &piece.b) - self.radius_mm;
        if piece.cut {
            d.max(p.z.abs() - self.half_length_mm)
        } else {
            d
        }
    }

    /// Points on the surface of piece `i` (tube, end caps and, where cut, the flat end face),
    /// spaced about a tenth of the wire diameter apart.
    #[must_use]
    pub fn surface_samples(&self, i: usize) -> Vec<Point3<f64>> {
        const ALONG: usize = 24;
        const AROUND: usize = 48;
        const LATITUDES: usize = 6;
        let piece = &self.pieces[i];
        let r = self.radius_mm;
        let (u, w, t) = frame(&(piece.b - piece.a));
        let len = (piece.b - piece.a).norm();
        let mut out = Vec::with_capacity((ALONG + 1 + 2 * LATITUDES) * AROUND * 3);
        let push = |p: Point3<f64>, out: &mut Vec<Point3<f64>>| {
            if piece.cut && p.z.abs() > self.half_length_mm {
                // Beyond the end plane: the face point below it, if the face reaches there.
                let q = Point3::new(p.x, p.y, p.z.signum() * self.half_length_mm);
                if point_segment(&q, &piece.a, &piece.b) <= r {
                    out.push(q);
                }
            } else {
                out.push(p);
            }
        };
        for k in 0..AROUND {
            let angle = std::f64::consts::TAU * k as f64 / AROUND as f64;
            let radial = u * angle.cos() + w * angle.sin();
            for j in 0..=ALONG {
                let c = piece.a + t * (len * j as f64 / ALONG as f64);
                // The tube, and (projected onto a cutting plane) the end face inside it.
                push(c + radial * r, &mut out);
                if piece.cut {
                    for scale in [2.0 / 3.0, 1.0 / 3.0] {
                        let p = c + radial * (r * scale);
                        if p.z.abs() > self.half_length_mm {
                            push(p, &mut out);
                        }
                    }
                }
            }
            for l in 1..=LATITUDES {
                let lat = std::f64::consts::FRAC_PI_2 * l as f64 / LATITUDES as f64;
                let (s, c) = lat.sin_cos();
                push(piece.a + (radial * c - t * s) * r, &mut out);
                push(piece.b + (radial * c + t * s) * r, &mut out);
            }
        }
        out
    }

    /// The largest distance by which the polyhedron of [`Self::hull_points`] reaches outside
    /// its piece, mm: at its vertices, r (1 / cos 16 deg - 1), 0.04 mm for a 2 mm wire (its
    /// facets lie closer).
    #[must_use]
    pub fn hull_excess_mm(&self) -> f64 {
        self.radius_mm * (1.0 / HULL_CAP_ANGLE_DEG.to_radians().cos() - 1.0)
    }

    /// Vertices of a convex polyhedron containing piece `i` (for a cut piece: containing the
    /// capsule cut by the end planes), at most [`Self::hull_excess_mm`] larger than the piece.
    ///
    /// The capsule is circumscribed by a polyhedron of 16 meridians and 4 latitudes per cap;
    /// that polyhedron is then clipped exactly by the end planes (its vertices inside, and where
    /// its edges cross the planes).
    #[must_use]
    pub fn hull_points(&self, i: usize) -> Vec<Point3<f64>> {
        const MERIDIANS: usize = 16;
        let piece = &self.pieces[i];
        let r = self.radius_mm;
        let (u, w, t) = frame(&(piece.b - piece.a));
        // Vertices on a sphere (or cylinder) of radius R: a facet whose corners lie within an
        // angle delta of its centre keeps at least R cos(delta) from the centre. The facets
        // span 22.5 by 22.5 degrees (16 meridians, latitudes 22.5 degrees apart), delta < 16.
        let r_cap = r / HULL_CAP_ANGLE_DEG.to_radians().cos();
        let r_tube = r_cap;
        // Rings from the pole at `a` to the pole at `b`.
        let mut rings: Vec<Vec<Point3<f64>>> = Vec::new();
        let ring = |c: Point3<f64>, radius: f64, offset: Vector3<f64>| -> Vec<Point3<f64>> {
            (0..MERIDIANS)
                .map(|k| {
                    let angle = std::f64::consts::TAU * (k as f64 + 0.5) / MERIDIANS as f64;
                    c + (u * angle.cos() + w * angle.sin()) * radius + offset
                })
                .collect()
        };
        rings.push(vec![piece.a - t * r_cap]);
        for lat in [67.5f64, 45.0, 22.5] {
            let (s, c) = lat.to_radians().sin_cos();
            rings.push(ring(piece.a, r_cap * c, -t * (r_cap * s)));
        }
        rings.push(ring(piece.a, r_tube, Vector3::zeros()));
        rings.push(ring(piece.b, r_tube, Vector3::zeros()));
        for lat in [22.5f64, 45.0, 67.5] {
            let (s, c) = lat.to_radians().sin_cos();
            rings.push(ring(piece.b, r_cap * c, t * (r_cap * s)));
        }
        rings.push(vec![piece.b + t * r_cap]);
        let all: Vec<Point3<f64>> = rings.iter().flatten().copied().collect();
        if !piece.cut {
            return all;
        }
        // Clip by the slab |z| <= h: the vertices inside, and every crossing of the planes by a
        // segment between two vertices (these include all edges of the polyhedron; the other
        // segments lie inside it, so their crossings do too).
        let h = self.half_length_mm;
        let mut out: Vec<Point3<f64>> = all.iter().filter(|p| p.z.abs() <= h).copied().collect();
        for (k, p) in all.iter().enumerate() {
            for q in &all[k + 1..] {
                for plane in [-h, h] {
                    if (p.z - plane) * (q.z - plane) < 0.0 {
                        let s = (plane - p.z) / (q.z - p.z);
                        out.push(p + (q - p) * s);
                    }
                }
            }
        }
        out
    }
}

/// The largest angle between a corner and the centre of a facet of the circumscribed capsule of
/// [`Wire::hull_points`] (22.5 by 22.5 degree facets), degrees.
const HULL_CAP_ANGLE_DEG: f64 = 16.0;

/// An orthonormal frame `(u, w, t)` with `t` along `d`.
fn frame(d: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let t = d.try_normalize(1e-12).unwrap_or_else(Vector3::z);
    let helper = if t.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = t.cross(&helper).normalize();
    let w = t.cross(&u);
    (u, w, t)
}

/// The smallest clearance between the wires of two springs of one `wire` at poses `pa` and
/// `pb`, mm: the gap between the closest wire surfaces, negative where they interpenetrate.
/// Gaps above 0.5 mm may read low.
///
/// Two uncut pieces are capsules: their clearance is the distance of the centrelines minus the
/// wire diameter, exactly. Where a cut piece is involved, the surface of each piece is sampled
/// (about 0.1 d apart) against the other's signed distance: minus the depth of the deepest
/// surface point inside the other piece, which is the same for overlaps up to a wire radius
/// (a few micrometres short at worst), and stays at about minus a radius for deeper ones.
#[must_use]
pub fn clearance_mm(wire: &Wire, pa: &SpringPose, pb: &SpringPose) -> f64 {
    let (ra, rb) = (
        pa.rotation.to_rotation_matrix(),
        pb.rotation.to_rotation_matrix(),
    );
    let to_world = |rot: &Rotation3<f64>, pose: &SpringPose, p: &Point3<f64>| -> Point3<f64> {
        pose.center_mm + rot * p.coords
    };
    let world_a: Vec<(Point3<f64>, Point3<f64>)> = wire
        .pieces
        .iter()
        .map(|p| (to_world(&ra, pa, &p.a), to_world(&ra, pa, &p.b)))
        .collect();
    let world_b: Vec<(Point3<f64>, Point3<f64>)> = wire
        .pieces
        .iter()
        .map(|p| (to_world(&rb, pb, &p.a), to_world(&rb, pb, &p.b)))
        .collect();
    // Local frames of each spring, for the signed distances.
    let a_from_b = |p: &Point3<f64>| -> Point3<f64> {
        Point3::from(ra.transpose() * (to_world(&rb, pb, p) - pa.center_mm))
    };
    let b_from_a = |p: &Point3<f64>| -> Point3<f64> {
        Point3::from(rb.transpose() * (to_world(&ra, pa, p) - pb.center_mm))
    };
    let r = wire.radius_mm;
    let mut best = f64::MAX;
    for (i, sa) in world_a.iter().enumerate() {
        for (j, sb) in world_b.iter().enumerate() {
            let capsules = segment_segment(&sa.0, &sa.1, &sb.0, &sb.1) - 2.0 * r;
            let cut = wire.pieces[i].cut || wire.pieces[j].cut;
            // A cut piece is a subset of its capsule: capsules apart by more than the sample
            // spacing cannot hold the minimum of a nearer pair.
            if !cut || capsules > best.min(0.5) {
                best = best.min(capsules);
                continue;
            }
            let mut local = f64::MAX;
            for p in wire.surface_samples(i) {
                local = local.min(wire.signed_distance(j, &b_from_a(&p)));
            }
            for p in wire.surface_samples(j) {
                local = local.min(wire.signed_distance(i, &a_from_b(&p)));
            }
            best = best.min(local);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn segments_are_as_far_apart_as_their_closest_points() {
        let p = |[x, y, z]: [f64; 3]| Point3::new(x, y, z);
        // Ends of the two segments, and their distance.
        #[rustfmt::skip]
        let cases = [
            // Crossing at right angles, 3 apart.
            ([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 3.0], [0.0, 1.0, 3.0], 3.0),
            // Parallel, overlapping: their distance apart.
            ([0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [1.0, 2.0, 0.0], [6.0, 2.0, 0.0], 2.0),
            // In line, apart: end to end.
            ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [5.0, 0.0, 0.0], 2.0),
            // A point and a segment: to its nearest end.
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [6.0, 4.0, 0.0], 5.0),
        ];
        for (a, b, c, e, expected) in cases {
            let d = segment_segment(&p(a), &p(b), &p(c), &p(e));
            assert!(
                (d - expected).abs() < 1e-12,
                "{a:?}-{b:?} to {c:?}-{e:?}: {d}"
            );
        }
    }

    #[test]
    fn only_the_ground_end_turns_are_cut() {
        let spec = SpringSpec::paper();
        let wire = Wire::new(&spec, 16);
        let cut: Vec<usize> = (0..wire.pieces.len())
            .filter(|&i| wire.pieces[i].cut)
            .collect();
        assert!(!cut.is_empty());
        // A turn or less at each end.
        assert!(cut.len() <= 2 * 16, "{cut:?}");
        let n = wire.pieces.len();
        assert!(cut.iter().all(|&i| i < 16 || i >= n - 16), "{cut:?}");
    }

    #[test]
    fn surface_samples_lie_on_the_piece_surface() {
        let spec = SpringSpec::paper();
        let wire = Wire::new(&spec, 16);
        for i in [0, 3, 40] {
            for p in wire.surface_samples(i) {
                let d = wire.signed_distance(i, &p);
                assert!(d.abs() < 1e-9, "piece {i}: {d}");
            }
        }
    }

    #[test]
    fn clearance_of_crossing_and_parallel_springs() {
        let spec = SpringSpec::paper();
        let wire = Wire::new(&spec, 16);
        // Two lying springs side by side, axes along x, OD + 1 mm apart: 1 mm clearance (up to
        // the polyline's chord sag).
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let at = |y: f64, z: f64| SpringPose {
            center_mm: Point3::new(0.0, y, z),
            rotation: q,
        };
        // The polyline's vertices are on the helix, its chords up to R (1 - cos(pi / 16)) inside.
        let sag = spec.coil_radius_mm() * (1.0 - (std::f64::consts::PI / 16.0).cos());
        let apart = clearance_mm(&wire, &at(0.0, 0.0), &at(19.0, 0.0));
        assert!(apart > 1.0 - 1e-6 && apart < 1.0 + 2.0 * sag, "{apart}");
        // Outer diameters overlapping by 0.5 mm: the wires cross, no deeper than that (they
        // cross a little off their outermost points).
        let deep = clearance_mm(&wire, &at(0.0, 0.0), &at(17.5, 0.0));
        assert!(deep > -0.5 - 1e-6 && deep < -0.1, "{deep}");
        // Two upright springs stacked end face on end face, 0.2 mm apart: the cut faces.
        let up = |z: f64| SpringPose {
            center_mm: Point3::new(0.0, 0.0, z),
            rotation: UnitQuaternion::identity(),
        };
        let stacked = clearance_mm(&wire, &up(0.0), &up(spec.free_length_mm + 0.2));
        assert!((stacked - 0.2).abs() < 0.01, "{stacked}");
        // Pressed 0.3 mm into each other: the deepest point of one inside the other is less
        // deep, where a face meets the thin ground tip of the other's end turn.
        let pressed = clearance_mm(&wire, &up(0.0), &up(spec.free_length_mm - 0.3));
        assert!(pressed < -0.1 && pressed > -0.3 - 1e-6, "{pressed}");
    }
}
