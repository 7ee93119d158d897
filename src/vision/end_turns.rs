//! Beyond the paper: where a side spring lies along its axis, from the pattern of the turns its
//! highlights are on, the closed end turns included.
//!
//! The highlights of the active turns lie one pitch apart: they say where that lattice is along
//! the axis, not where the spring is, since a spring screwed along its axis by a pitch looks
//! the same there. Its closed end turns break the pattern. Their pitch drops to the wire
//! diameter, so their highlights sit closer together and, since the wire's lead angle shrinks,
//! farther round the coil. Each highlight near the spring's line in the left image is matched
//! with the optics model ([`super::specular::mirror_points`]) for pitches from the wire
//! diameter to the pitch, and the one that puts the mirror point on it gives its station (its
//! wire's height along the axis). The stations are then matched against the wire's modelled
//! profile ([`crate::spring::WireProfile`]) for every phase of the spring's turn about its
//! axis; the best phase gives the centre's place. It is used only where the silhouette's ends
//! ([`super::ends`]) were not, and only when that phase explains the stations clearly better
//! than any that puts the centre a millimetre or more elsewhere.

use super::highlights::{Highlight, HighlightClass};
use super::pose::{Pose, PoseConfig};
use crate::calib::RectifiedRig;
use crate::spring::{EndType, SpringSpec, WireProfile};
use nalgebra::{Point2, Point3, Vector2};

/// Local pitches tried for each highlight, from the wire diameter to the pitch.
const PITCH_STEPS: usize = 7;
/// Phases of the spring's turn tried, per turn.
const PHASE_STEPS: usize = 360;
/// Samples per turn of the wire profile.
const PROFILE_SAMPLES_PER_TURN: usize = 720;
/// Largest distance, px, of a highlight across the axis from its best mirror point.
const MAX_ACROSS_PX: f64 = 1.2;
/// A station farther than this from its modelled turn, mm, counts as that far (a highlight of
/// something else near the line).
const STATION_CAP_MM: f64 = 1.5;
/// Rounds of matching stations to turns and moving the centre.
const MATCH_ROUNDS: usize = 4;
/// Fewest stations to fit.
const MIN_STATIONS: usize = 4;
/// Another phase counts as a rival when it puts the centre this far from the best, mm.
const RIVAL_MM: f64 = 1.0;
/// More highlights than this per turn near a spring's line (and as many again) is no spring
/// but a texture: the end turns are not read there.
const MAX_HIGHLIGHTS_PER_TURN: usize = 8;

/// One highlight's station: its wire's height along the axis from the pose's centre, mm, for
/// the local pitch whose mirror point lands on it (across the axis, in the left image).
/// `image_axis`: the axis' unit direction in the left image.
fn station_mm(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    pose: &Pose,
    light: &Point3<f64>,
    image_axis: &Vector2<f64>,
    at_px: [f64; 2],
) -> Option<f64> {
    let observed = Point2::from(at_px);
    let mut best: Option<(f64, f64)> = None;
    for k in 0..PITCH_STEPS {
        let mut local = spring.clone();
        local.pitch_mm = spring.wire_diameter_mm
            + (spring.pitch_mm - spring.wire_diameter_mm) * k as f64 / (PITCH_STEPS - 1) as f64;
        let Some(mirror) = super::specular::left_mirror_point(
            rig,
            &local,
            &pose.center,
            &pose.axis,
            &observed,
            light,
        ) else {
            continue;
        };
        let d = observed - rig.project_left(&mirror);
        let across_px = super::optics::across_px(&d, image_axis).abs();
        let under = super::optics::axis_center(&mirror, &pose.axis, &local, Some(light));
        let station = (under - pose.center).dot(&pose.axis);
        if best.is_none_or(|(a, _)| across_px < a) {
            best = Some((across_px, station));
        }
    }
    best.filter(|(a, _)| *a <= MAX_ACROSS_PX).map(|(_, s)| s)
}

/// The centre's shift that best explains `stations` (mm from the first centre) for a spring
/// turned by `phase` (turns), and its cost: the capped squared distances of the stations from
/// their nearest modelled turns, plus the cap for every modelled turn inside the stations'
/// span that shows none. `top_reach_mm`: how far above the wire's centre its highlight sits
/// along the axis (a highlight that would lie beyond the end plane is ground away).
fn phase_fit(
    profile: &WireProfile,
    stations: &[f64],
    phase: f64,
    half_length_mm: f64,
    top_reach_mm: f64,
) -> Option<(f64, f64)> {
    let turns: Vec<f64> = (0..)
        .map(|k| phase + f64::from(k))
        .take_while(|u| *u <= profile.turns)
        .filter_map(|u| profile.height_at_mm(u))
        .filter(|z| z + top_reach_mm < half_length_mm)
        .collect();
    if turns.is_empty() {
        return None;
    }
    let nearest = |s: f64, shift: f64| {
        turns
            .iter()
            .map(|z| s - (z + shift))
            .min_by(|a, b| a.abs().total_cmp(&b.abs()))
            .unwrap_or(f64::MAX)
    };
    // Start from the median distance of the stations from their nearest modelled turns.
    let mut first: Vec<f64> = stations.iter().map(|&s| nearest(s, 0.0)).collect();
    first.sort_by(f64::total_cmp);
    let mut shift = first[first.len() / 2];
    for _ in 0..MATCH_ROUNDS {
        let close: Vec<f64> = stations
            .iter()
            .map(|&s| nearest(s, shift))
            .filter(|r| r.abs() < STATION_CAP_MM)
            .collect();
        if close.is_empty() {
            break;
        }
        // Stations are heights from the first centre; moving the centre by `shift` puts the
        // modelled turn at height z there at z + shift.
        shift += close.iter().sum::<f64>() / close.len() as f64;
    }
    let cap = STATION_CAP_MM * STATION_CAP_MM;
    let mut cost: f64 = stations
        .iter()
        .map(|&s| nearest(s, shift).powi(2).min(cap))
        .sum();
    let (lo, hi) = stations
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &s| (a.min(s), b.max(s)));
    let missing = turns
        .iter()
        .map(|z| z + shift)
        .filter(|z| *z > lo + STATION_CAP_MM && *z < hi - STATION_CAP_MM)
        .filter(|z| !stations.iter().any(|s| (s - z).abs() < STATION_CAP_MM))
        .count();
    cost += missing as f64 * cap;
    Some((shift, cost))
}

/// The best phase of the spring's turn for `stations`: the centre's shift, its cost, and the
/// lowest cost of a phase whose shift lies [`RIVAL_MM`] or more away (`f64::MAX` if none).
fn best_phase(
    profile: &WireProfile,
    stations: &[f64],
    half_length_mm: f64,
    top_reach_mm: f64,
) -> Option<(f64, f64, f64)> {
    let fits: Vec<(f64, f64)> = (0..PHASE_STEPS)
        .filter_map(|k| {
            phase_fit(
                profile,
                stations,
                k as f64 / PHASE_STEPS as f64,
                half_length_mm,
                top_reach_mm,
            )
        })
        .collect();
    let &(shift, cost) = fits.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
    let rival = fits
        .iter()
        .filter(|(s, _)| (s - shift).abs() >= RIVAL_MM)
        .map(|(_, c)| *c)
        .fold(f64::MAX, f64::min);
    Some((shift, cost, rival))
}

/// Moves a side spring's centre along its axis to where its highlights' turns, the closed end
/// turns included, put it (see the module doc), when the silhouette's ends were not used.
/// Returns the shift applied, mm along the axis.
pub fn refine_along_axis(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    left_highlights: &[Highlight],
    pose: &mut Pose,
) -> Option<f64> {
    if !config.refine_end_turns
        || spring.end_type == EndType::Open
        || pose.ends_shift_mm.is_some()
        || pose.theta_deg < config.end_turns_min_theta_deg
    {
        return None;
    }
    let light = config.model_light_mm(rig);
    let image_axis = super::optics::left_image_axis(rig, &pose.center, &pose.axis)?;
    let half = 0.5 * spring.free_length_mm;
    // Only highlights near the spring's line in the image are looked at: within its length
    // and an end's reach along it, and across it no farther than a mirror point on its coil
    // can lie (the coil's outer radius at the spring's nearest end, and the across tolerance).
    let centre_px = rig.project_left(&pose.center);
    let nearest_mm = (pose.center.z - half).max(1.0);
    let reach_px = (half + spring.outer_diameter_mm) * rig.focal_px / pose.center.z.max(1.0);
    let across_limit_px =
        2.0 * 0.5 * spring.outer_diameter_mm * rig.focal_px / nearest_mm + MAX_ACROSS_PX;
    let near: Vec<[f64; 2]> = left_highlights
        .iter()
        .filter(|h| h.class == HighlightClass::Side)
        .filter(|h| {
            let d = Point2::from(h.centroid_px) - centre_px;
            d.norm() <= reach_px
                && super::optics::across_px(&d, &image_axis).abs() <= across_limit_px
        })
        .map(|h| h.centroid_px)
        .collect();
    // A coil shows a highlight or two per turn on its line (the turns' tops, the inner wall
    // through the gaps); many more is no spring but a texture, and the end turns are not read
    // there (this also bounds the work).
    let max_near = MAX_HIGHLIGHTS_PER_TURN
        * (spring.free_length_mm / spring.pitch_mm).ceil() as usize
        + MAX_HIGHLIGHTS_PER_TURN;
    if near.len() > max_near {
        return None;
    }
    let mut stations: Vec<f64> = near
        .iter()
        .filter_map(|&at| station_mm(rig, spring, pose, &light, &image_axis, at))
        .filter(|s| s.abs() <= half + spring.wire_diameter_mm)
        .collect();
    if stations.len() < MIN_STATIONS {
        return None;
    }
    stations.sort_by(f64::total_cmp);
    // The active turns lie a pitch apart; a spring's inclination a little off scales their
    // stations (on a steep spring the axis' image is foreshortened by cos theta). Their
    // median spacing sets the scale back.
    let mut spacings: Vec<f64> = stations
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.7 * spring.pitch_mm && *d < 1.3 * spring.pitch_mm)
        .collect();
    if spacings.len() >= 2 {
        spacings.sort_by(f64::total_cmp);
        let scale = spring.pitch_mm / spacings[spacings.len() / 2];
        for s in &mut stations {
            *s *= scale;
        }
    }
    let profile = spring.wire_profile(PROFILE_SAMPLES_PER_TURN);
    let top_reach_mm = 0.5 * spring.wire_diameter_mm * pose.theta_deg.to_radians().sin();
    let (shift, cost, rival) = best_phase(&profile, &stations, half, top_reach_mm)?;
    if rival - cost < config.end_turns_min_margin_mm2
        || shift.abs() > 0.5 * spring.pitch_mm + config.ends_tolerance_mm
    {
        return None;
    }
    pose.center += pose.axis * shift;
    pose.height_mm = rig.reference_plane.height_mm(&pose.center);
    Some(shift)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The modelled stations of a paper spring turned by `phase`, seen from a centre `off_mm`
    /// below the true one (so the fit should move it up by that much).
    fn stations(profile: &WireProfile, phase: f64, off_mm: f64, top_reach_mm: f64) -> Vec<f64> {
        (0..)
            .map(|k| phase + f64::from(k))
            .take_while(|u| *u <= profile.turns)
            .filter_map(|u| profile.height_at_mm(u))
            .filter(|z| z + top_reach_mm < 17.0)
            .map(|z| z + off_mm)
            .collect()
    }

    #[test]
    fn the_end_turns_tell_where_the_spring_is_and_the_active_turns_alone_do_not() {
        let spring = SpringSpec::paper();
        let profile = spring.wire_profile(PROFILE_SAMPLES_PER_TURN);
        let reach = 0.9;
        for (phase, off) in [(0.1, 1.3), (0.45, -2.0), (0.8, 0.6)] {
            let all = stations(&profile, phase, off, reach);
            let (shift, cost, rival) = best_phase(&profile, &all, 17.0, reach).unwrap();
            assert!(
                (shift - off).abs() < 0.05,
                "phase {phase}: shift {shift} for {off}"
            );
            // Clear of what the weighted preset asks for (pose.end_turns_min_margin_mm2 0.1).
            assert!(
                cost < 0.01 && rival > 0.12,
                "phase {phase}: cost {cost}, rival {rival}"
            );
            // Without the closed end turns (the outermost 4 mm at each end) any phase explains
            // the rest as well, one pitch along.
            let active: Vec<f64> = all
                .iter()
                .copied()
                .filter(|s| (s - off).abs() < 13.0)
                .collect();
            let (_, cost, rival) = best_phase(&profile, &active, 17.0, reach).unwrap();
            assert!(rival - cost < 0.05, "phase {phase}: {cost} against {rival}");
        }
    }

    #[test]
    fn the_wire_profile_closes_its_end_turns_and_keeps_the_pitch_between() {
        let spring = SpringSpec::paper();
        let profile = spring.wire_profile(PROFILE_SAMPLES_PER_TURN);
        let rise =
            |u: f64| profile.height_at_mm(u + 1.0).unwrap() - profile.height_at_mm(u).unwrap();
        // A turn in the middle rises by the pitch, the first by little more than the wire.
        let middle = 0.5 * profile.turns - 0.5;
        assert!(
            (rise(middle) - spring.pitch_mm).abs() < 0.1,
            "{}",
            rise(middle)
        );
        assert!(
            rise(0.0) < 0.5 * (spring.wire_diameter_mm + spring.pitch_mm),
            "{}",
            rise(0.0)
        );
        assert_eq!(profile.height_at_mm(profile.turns + 0.1), None);
    }
}
