//! The optics of a highlight on a coil's wire: where the wire's normal halves the directions
//! to the camera and to the light (the mirror condition), the axis point under a highlight and
//! back, and small image-direction helpers. Shared by the pose, the specular model, the end
//! turns and the drawn scenes.

use crate::calib::RectifiedRig;
use crate::spring::SpringSpec;
use nalgebra::{Point3, Vector3};

/// The unit direction of `axis` (through `center`) in the left image, `None` when it points at
/// the camera.
pub fn left_image_axis(
    rig: &RectifiedRig,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
) -> Option<nalgebra::Vector2<f64>> {
    (rig.project_left(&(center + axis)) - rig.project_left(center)).try_normalize(1e-9)
}

/// The part of the image offset `d` across the unit image direction `u`, px (signed).
pub fn across_px(d: &nalgebra::Vector2<f64>, u: &nalgebra::Vector2<f64>) -> f64 {
    d.y * u.x - d.x * u.y
}

/// Two unit vectors across `axis` and across each other (nalgebra's orthonormal subspace
/// basis); for a zero `axis`, the x and y axes.
#[must_use]
pub fn across_axis(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let mut basis = [Vector3::x(), Vector3::y()];
    if let Some(unit) = axis.try_normalize(1e-12) {
        let mut k = 0;
        Vector3::orthonormal_subspace_basis(&[unit], |v| {
            basis[k] = *v;
            k += 1;
            k < 2
        });
    }
    (basis[0], basis[1])
}

/// The surface normal at a highlight at `surface`: halfway between the directions to the
/// camera (the origin) and to the light (`None`: at the camera, the normal faces the camera).
pub fn highlight_normal(surface: &Point3<f64>, light_mm: Option<&Point3<f64>>) -> Vector3<f64> {
    let to_camera = -surface.coords.normalize();
    light_mm
        .and_then(|l| half_vector(surface, &Point3::origin(), l))
        .unwrap_or(to_camera)
}

/// The mirror normal at `surface` for `camera` and `light`: the unit vector halving the
/// directions to them. `None` where one of them is at the point or they are opposite.
pub fn half_vector(
    surface: &Point3<f64>,
    camera: &Point3<f64>,
    light: &Point3<f64>,
) -> Option<Vector3<f64>> {
    let to_camera = (camera - surface).try_normalize(1e-9)?;
    let to_light = (light - surface).try_normalize(1e-9)?;
    (to_camera + to_light).try_normalize(1e-9)
}

/// The axis point under a side highlight. A highlight lies where the wire's surface normal `n`
/// halves the directions to the camera and to the light (the mirror condition); with the light
/// at the camera `n` is the reversed view ray. The wire's centre is `r_wire` behind the surface
/// along `n`, and the axis `R_coil` from the wire's centre against the radial direction. The
/// wire's cross-section normals lie in the plane across the wire's own direction, which the
/// helix tilts by its lead angle: the radial direction is `n`'s component across the axis
/// turned about the axis by `asin((n . axis) k / (R_coil |n_across|))`, `k = pitch / 2 pi`
/// (signed by the coil's hand). For a lying spring under the camera that is `R_coil + r_wire`
/// straight down; an inclined one is seen from above its top, so the axis lies a full coil
/// radius across, and the highlight sits off the top by about `k tan theta` sideways.
#[must_use]
pub fn axis_center(
    surface: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Point3<f64> {
    surface - surface_offset(surface, axis, spring, light_mm)
}

/// From the axis to a highlight at `surface`: `R_coil` along the radial direction and `r_wire`
/// along the normal (see [`axis_center`]).
fn surface_offset(
    surface: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Vector3<f64> {
    let n = highlight_normal(surface, light_mm);
    let along = axis.dot(&n);
    let across = n - axis * along;
    let radius = spring.coil_radius_mm();
    let radial = match across.try_normalize(1e-9) {
        Some(u) => {
            let lead_mm = spring.hand.sign() * spring.pitch_mm / std::f64::consts::TAU;
            let sin_turn = (along * lead_mm / (radius * across.norm())).clamp(-1.0, 1.0);
            let cos_turn = (1.0 - sin_turn * sin_turn).sqrt();
            (u * cos_turn + axis.cross(&u) * sin_turn) * radius
        }
        None => Vector3::zeros(),
    };
    radial + n * (0.5 * spring.wire_diameter_mm)
}

/// The highlight point that [`axis_center`] maps back to the axis: the inverse, for drawn
/// scenes and tests.
#[must_use]
pub fn surface_point(
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Point3<f64> {
    // Fixed-point iteration: the normal depends on the surface point itself.
    let mut p = *center;
    for _ in 0..16 {
        p = center + surface_offset(&p, axis, spring, light_mm);
    }
    p
}

#[cfg(test)]
pub(crate) mod testing {
    //! The simulator's wire as the truth the optics are checked against.
    use super::*;

    /// The mirror point on the simulated wire nearest the middle of the spring: where the tube's
    /// normal (across the centreline's tangent) can equal the half-vector `h`, on the side facing
    /// the cameras. Returned in the camera frame, with the spring's pose `(center, rotation)`.
    pub(crate) fn true_highlight(
        spec: &SpringSpec,
        center: &Point3<f64>,
        rotation: &nalgebra::Rotation3<f64>,
        light: Option<&Point3<f64>>,
    ) -> Point3<f64> {
        let line = crate::spring::Centreline::new(spec, 720);
        let r = line.wire_radius_mm;
        let mut best: Option<(f64, Point3<f64>)> = None;
        for i in 0..line.segments() {
            let (p0, p1) = (
                center + rotation * line.points[i].coords,
                center + rotation * line.points[i + 1].coords,
            );
            let (t0, t1) = (rotation * line.tangents[i], rotation * line.tangents[i + 1]);
            // The normal at the surface point is h; iterate since h depends on that point.
            let mut h = highlight_normal(&p0, light);
            let (mut f0, mut f1) = (h.dot(&t0), h.dot(&t1));
            for _ in 0..3 {
                if f0.signum() == f1.signum() {
                    break;
                }
                let w = f0 / (f0 - f1);
                let surface = p0 + (p1 - p0) * w + h * r;
                h = highlight_normal(&surface, light);
                (f0, f1) = (h.dot(&t0), h.dot(&t1));
            }
            if f0.signum() == f1.signum() {
                continue;
            }
            let w = f0 / (f0 - f1);
            let wire = p0 + (p1 - p0) * w;
            // The side facing the cameras: the normal points away from the axis.
            let radial = wire - center;
            if radial.dot(&h) <= 0.0 {
                continue;
            }
            let along = (wire - center).dot(&(rotation * Vector3::z())).abs();
            if best.as_ref().is_none_or(|(a, _)| along < *a) {
                best = Some((along, wire + h * r));
            }
        }
        best.expect("a highlight on the wire").1
    }

    /// The paper's spring wound right- and left-handed.
    pub(crate) fn both_hands() -> [SpringSpec; 2] {
        [
            crate::spring::CoilHand::Right,
            crate::spring::CoilHand::Left,
        ]
        .map(|hand| SpringSpec {
            hand,
            ..SpringSpec::paper()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{both_hands, true_highlight};
    use super::*;

    #[test]
    fn surface_point_inverts_axis_center() {
        let spring = SpringSpec::paper();
        let center = Point3::new(40.0, -20.0, 760.0);
        let axis = Vector3::new(0.8, 0.1, -0.4).normalize();
        for light in [None, Some(Point3::new(25.5, -70.0, 0.0))] {
            let s = surface_point(&center, &axis, &spring, light.as_ref());
            assert!((axis_center(&s, &axis, &spring, light.as_ref()) - center).norm() < 1e-6);
        }
        // A lying spring under the camera: the highlight is one outer radius above the axis.
        let flat = Vector3::x();
        let s = surface_point(&Point3::new(0.0, 0.0, 760.0), &flat, &spring, None);
        assert!((s.z - (760.0 - 9.0)).abs() < 1e-9);
    }

    #[test]
    fn axis_center_follows_the_helix_lead_on_inclined_springs() {
        let light = Point3::new(25.5, -70.0, 0.0);
        let center = Point3::new(30.0, 10.0, 760.0);
        for spec in both_hands() {
            let hand = spec.hand;
            for theta_deg in [0.0_f64, 20.0, 45.0, 60.0] {
                // Axis (local z) inclined by theta from the floor (camera z is depth), toward
                // the cameras; the spring turned about its axis by an odd angle.
                let t = theta_deg.to_radians();
                let tilt = nalgebra::Rotation3::rotation_between(
                    &Vector3::z(),
                    &Vector3::new(t.cos() * 0.6, t.cos() * 0.8, -t.sin()),
                )
                .unwrap();
                let rotation = tilt * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
                let axis = rotation * Vector3::z();
                let surface = true_highlight(&spec, &center, &rotation, Some(&light));
                let found = axis_center(&surface, &axis, &spec, Some(&light));
                let off = found - center;
                let off_axis_mm = (off - axis * off.dot(&axis)).norm();
                assert!(
                    off_axis_mm < 0.01,
                    "{hand:?} theta {theta_deg}: {off_axis_mm:.3} mm off the axis"
                );
                // Without the lead the axis point would be about k tan(theta) to the side.
                let lead_free = SpringSpec {
                    pitch_mm: 1e-9,
                    ..spec.clone()
                };
                let plain = axis_center(&surface, &axis, &lead_free, Some(&light)) - center;
                let plain_mm = (plain - axis * plain.dot(&axis)).norm();
                if theta_deg >= 45.0 {
                    assert!(plain_mm > 0.5, "{hand:?} theta {theta_deg}: {plain_mm:.3}");
                }
            }
        }
    }
}
