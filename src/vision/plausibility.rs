//! Plausibility tests: correspondences that cannot be a spring, dropped with the reason kept
//! (the workbench shows it): the inner wall of a coil seen through it, a body reaching into the
//! floor or above the box.

use super::VisionConfig;
use super::highlights::Highlight;
use super::output::{Spring, SpringKind};
use super::pose::Pose;
use super::stereo::GroupMatch;
use crate::calib::RectifiedRig;

/// A correspondence whose spring was dropped by a plausibility test, and why: what the
/// workbench shows when an engineer asks about a group that matched but gave no spring.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The spring as estimated (its `id` is meaningless).
    pub spring: Spring,
    /// Which test dropped it, with its numbers and the preset field that sets the limit.
    pub reason: String,
}

/// Mean signed curvature `h_cm` of the left highlights of `pairs`, signed positive where a
/// highlight is hollow toward the image of the spring's higher end (`pose.axis` points there).
/// The hollow side of a highlight is where its ends bend: the sign of `mu'21` along the normal
/// of its long axis.
#[must_use]
pub fn hollow_toward_higher_end(
    rig: &RectifiedRig,
    pose: &Pose,
    highlights: &[Highlight],
    pairs: &[(usize, usize)],
) -> f64 {
    let p0 = rig.project_left(&pose.center);
    let p1 = rig.project_left(&(pose.center + pose.axis * 5.0));
    let Some(up) = (p1 - p0).try_normalize(1e-9) else {
        return 0.0;
    };
    let mut sum = 0.0;
    let mut n = 0.0;
    for &(l, _) in pairs {
        let Some(h) = highlights.get(l) else {
            continue;
        };
        let (s, c) = h.long_axis_rad.sin_cos();
        let normal = nalgebra::Vector2::new(-s, c);
        sum += h.curvature * normal.dot(&up).signum();
        n += 1.0;
    }
    if n > 0.0 { sum / n } else { 0.0 }
}

/// Heights of the lowest and the highest point of a detected spring's body above the reference
/// plane, mm: the centre's height less and plus half the length times the sine of the
/// inclination and the outer radius times its cosine.
pub fn body_heights_mm(s: &Spring, spring: &crate::spring::SpringSpec) -> (f64, f64) {
    let theta = s.theta_deg.to_radians();
    let reach =
        0.5 * spring.free_length_mm * theta.sin() + 0.5 * spring.outer_diameter_mm * theta.cos();
    (s.height_mm - reach, s.height_mm + reach)
}

/// Why a detected spring cannot be one, if it cannot: its pose has numbers that are not finite,
/// its body would reach into the floor (`pose.max_below_floor_mm`) or higher than the box
/// allows (`pose.max_above_floor_mm`).
pub fn implausible_reason(s: &Spring, params: &VisionConfig) -> Option<String> {
    let bad = s.non_finite_fields();
    if !bad.is_empty() {
        return Some(format!(
            "no finite pose: {} not a finite number (the parallax correction or the rig's \
             numbers put it out of reach)",
            bad.join(", ")
        ));
    }
    let (lowest, highest) = body_heights_mm(s, &params.spring);
    let below = params.pose.max_below_floor_mm;
    if lowest < -below {
        return Some(format!(
            "below the floor: its body would reach {:.1} mm under the reference plane (limit \
             {below:.1} mm, pose.max_below_floor_mm)",
            -lowest
        ));
    }
    match params.pose.max_above_floor_mm {
        Some(limit) if highest > limit => Some(format!(
            "above the box: its body would reach {highest:.1} mm over the reference plane (limit \
             {limit:.1} mm, pose.max_above_floor_mm)"
        )),
        _ => None,
    }
}

/// Drops side springs that are the inside of another one seen through it. Two views of one coil
/// give two rows of highlights: the tops of the turns facing the cameras (the spring) and, through
/// the gaps between the turns or down the open end of a steep spring, the inner wall on the far
/// side of the coil. Taken for an outer surface, the inner row reads as a parallel spring about
/// two coil radii further from the cameras, straight behind the real one across its axis (along
/// the axis it can sit anywhere within the part that can be seen through). A real spring cannot
/// be there: it would fill the coil of the other.
///
/// `s` is such a ghost of `u` when their axes agree within 15 deg, the offset of `s` from `u`
/// across `u`'s axis points away from the cameras (between 0.3 and 1.5 times the expected
/// `R_coil (1 + |v_perp|)`, with `v_perp` the view ray's component across the axis) and deviates
/// from that direction by at most `lateral_mm`, and along the axis it is within half a spring
/// length plus a coil radius. (Two real parallel springs side by side are a diameter apart
/// sideways; nested ones interleave their turns and are not straight behind each other.)
pub fn suppress_see_through(
    sorted: Vec<(f64, Spring)>,
    spring: &crate::spring::SpringSpec,
    lateral_mm: f64,
) -> (Vec<(f64, Spring)>, Vec<Rejected>) {
    use nalgebra::Vector3;
    let rc = spring.coil_radius_mm();
    let max_along = 0.5 * spring.free_length_mm + rc;
    let ghost_of = |s: &Spring, u: &Spring| -> bool {
        if s.kind != SpringKind::Side || u.kind != SpringKind::Side {
            return false;
        }
        let a = Vector3::from(u.axis);
        if a.dot(&Vector3::from(s.axis)).abs() < 15f64.to_radians().cos() {
            return false;
        }
        let cu = Vector3::from(u.center_mm);
        let d = Vector3::from(s.center_mm) - cu;
        let along = d.dot(&a);
        if along.abs() > max_along {
            return false;
        }
        let across = d - a * along;
        let Some(view) = cu.try_normalize(1e-9) else {
            return false;
        };
        let perp = view - a * a.dot(&view);
        let len = perp.norm();
        if len < 1e-6 {
            return false;
        }
        let away = perp / len;
        let depth = across.dot(&away);
        let expected = rc * (1.0 + len);
        (0.3 * expected..=1.5 * expected).contains(&depth)
            && (across - away * depth).norm() <= lateral_mm
    };
    let behind: Vec<Option<usize>> = sorted
        .iter()
        .map(|(_, s)| {
            sorted
                .iter()
                .find(|(_, u)| !std::ptr::eq(s, u) && ghost_of(s, u))
                .map(|(_, u)| u.left.source_id)
        })
        .collect();
    let mut kept = Vec::with_capacity(sorted.len());
    let mut ghosts = Vec::new();
    for (entry, front) in sorted.into_iter().zip(behind) {
        match front {
            Some(group) => ghosts.push(Rejected {
                reason: format!(
                    "seen through: the inner wall of the spring of left group {group}, straight \
                     behind it (pose.suppress_see_through, pose.see_through_lateral_mm)"
                ),
                spring: entry.1,
            }),
            None => kept.push(entry),
        }
    }
    (kept, ghosts)
}

/// Why a side spring's highlights are the inner wall of a coil seen through it, if they are:
/// judged only where it applies (`pose.reject_inner_wall`, an inclined spring whose higher end
/// stereo told), when they are hollow toward its lower end ([`hollow_toward_higher_end`]).
#[must_use]
pub fn inner_wall(
    rig: &RectifiedRig,
    params: &VisionConfig,
    pose: &Pose,
    highlights: &[Highlight],
    m: &GroupMatch,
) -> Option<String> {
    let c = &params.pose;
    if !(c.reject_inner_wall
        && pose.axis_sign_known
        && pose.theta_deg >= c.inner_wall_min_theta_deg)
    {
        return None;
    }
    let hollow = hollow_toward_higher_end(rig, pose, highlights, &m.pairs);
    (hollow < -c.inner_wall_min_curvature).then(|| {
        format!(
            "inner wall: its highlights are hollow toward the lower end (mean signed h_cm \
             {hollow:.3}, limit -{:.3}, pose.inner_wall_min_curvature)",
            c.inner_wall_min_curvature
        )
    })
}

/// Splits the springs into those that can be springs and those that cannot
/// ([`implausible_reason`]: reaching into the floor or above the box), with the reason.
#[must_use]
pub fn drop_implausible(
    springs: Vec<(f64, Spring)>,
    params: &VisionConfig,
) -> (Vec<(f64, Spring)>, Vec<Rejected>) {
    let mut kept = Vec::with_capacity(springs.len());
    let mut rejected = Vec::new();
    for (height, spring) in springs {
        match implausible_reason(&spring, params) {
            Some(reason) => rejected.push(Rejected { reason, spring }),
            None => kept.push((height, spring)),
        }
    }
    (kept, rejected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::grasp::GraspMode;
    use crate::vision::output::ImageRef;
    use nalgebra::{Point3, Vector3};

    fn image_ref() -> ImageRef {
        ImageRef {
            centroid_px: [0.0, 0.0],
            highlights: vec![0, 1, 2, 3, 4],
            source_id: 0,
        }
    }

    /// A side spring at `center` (left camera frame, mm) with `axis`, 782 mm reference plane.
    fn side(center: [f64; 3], axis: Vector3<f64>) -> (f64, Spring) {
        let axis = axis.normalize();
        let theta = axis.z.abs().asin().to_degrees();
        let spring = Spring {
            id: 0,
            kind: SpringKind::Side,
            center_mm: center,
            axis: [axis.x, axis.y, axis.z],
            height_mm: 782.0 - center[2],
            theta_deg: theta,
            phi_deg: 0.0,
            grasp_mm: center,
            grasp_mode: GraspMode::Center,
            confidence: 1.0,
            method: "group".to_owned(),
            disparity_px: 0.0,
            corrected_disparity_px: 0.0,
            surface_depth_mm: center[2],
            theta_acos_deg: None,
            theta_stereo_deg: None,
            axis_sign_known: true,
            ends_shift_mm: None,
            specular_parallax_px: None,
            mirror_fit_rms_px: None,
            end_turns_shift_mm: None,
            left: image_ref(),
            right: image_ref(),
        };
        (782.0 - center[2], spring)
    }

    fn kept(springs: Vec<(f64, Spring)>) -> Vec<[f64; 3]> {
        let spec = crate::spring::SpringSpec::paper();
        suppress_see_through(springs, &spec, 3.0)
            .0
            .into_iter()
            .map(|(_, s)| s.center_mm)
            .collect()
    }

    #[test]
    fn the_inner_row_of_a_lying_spring_is_dropped_and_its_neighbours_kept() {
        // The paper's spring: coil radius 8 mm, so the inner row reads 2 * 8 mm further away.
        let x = Vector3::x();
        let top = side([0.0, 0.0, 760.0], x);
        let ghost = side([1.0, 0.5, 776.0], x);
        let beside = side([0.0, 18.5, 760.5], x);
        let beside_lower = side([0.0, -18.0, 768.0], x);
        let out = kept(vec![
            top.clone(),
            ghost,
            beside.clone(),
            beside_lower.clone(),
        ]);
        assert_eq!(
            out,
            vec![
                top.1.center_mm,
                beside.1.center_mm,
                beside_lower.1.center_mm
            ]
        );
    }

    #[test]
    fn the_inner_wall_of_a_steep_spring_is_dropped_wherever_it_sits_along_the_axis() {
        // Axis 70 deg from the floor, toward the cameras (z < 0) and +x.
        let axis = Vector3::new(70f64.to_radians().cos(), 0.0, -70f64.to_radians().sin());
        let center = Point3::new(0.0, 0.0, 750.0);
        let view = center.coords.normalize();
        let perp = view - axis * axis.dot(&view);
        let away = perp.normalize();
        let rc = crate::spring::SpringSpec::paper().coil_radius_mm();
        let ghost_at = center + away * rc * (1.0 + perp.norm()) + axis * 12.0;
        let real = side([center.x, center.y, center.z], axis);
        let ghost = side([ghost_at.x, ghost_at.y, ghost_at.z], axis);
        assert_eq!(kept(vec![ghost, real.clone()]), vec![real.1.center_mm]);
        // Beyond half a length along the axis it is another spring end to end with it.
        let far = center + away * rc * (1.0 + perp.norm()) + axis * 30.0;
        let end_to_end = side([far.x, far.y, far.z], axis);
        assert_eq!(kept(vec![end_to_end, real]).len(), 2);
    }

    #[test]
    fn a_spring_reaching_into_the_floor_is_no_spring() {
        let spec = crate::spring::SpringSpec::paper();
        // Lying on the floor: the centre one outer radius up, the lowest point at 0.
        let (_, lying) = side([0.0, 0.0, 782.0 - 9.0], Vector3::x());
        let (low, high) = body_heights_mm(&lying, &spec);
        assert!(
            low.abs() < 1e-9 && (high - 18.0).abs() < 1e-9,
            "{low} {high}"
        );
        let (_, sunk) = side([0.0, 0.0, 782.0 - 4.0], Vector3::x());
        assert!((body_heights_mm(&sunk, &spec).0 + 5.0).abs() < 1e-9);
        // Upright: half the length under and over the centre.
        let (_, upright) = side([0.0, 0.0, 782.0 - 17.0], -Vector3::z());
        let (low, high) = body_heights_mm(&upright, &spec);
        assert!(
            low.abs() < 1e-9 && (high - 34.0).abs() < 1e-9,
            "{low} {high}"
        );
    }

    #[test]
    fn a_spring_with_a_number_that_is_not_finite_is_no_spring() {
        let params = VisionConfig::paper();
        let (_, mut s) = side([0.0, 0.0, 770.0], Vector3::x());
        assert!(implausible_reason(&s, &params).is_none());
        s.center_mm[2] = f64::NAN;
        s.theta_stereo_deg = Some(f64::INFINITY);
        let reason = implausible_reason(&s, &params).expect("refused");
        assert!(
            reason.contains("center_mm") && reason.contains("theta_stereo_deg"),
            "{reason}"
        );
        let (kept, rejected) = drop_implausible(vec![(0.0, s)], &params);
        assert!(kept.is_empty());
        assert_eq!(rejected.len(), 1);
    }
}
