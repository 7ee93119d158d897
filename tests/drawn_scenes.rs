//! The whole pipeline on drawn scenes (schematic springs at known poses): the geometry of
#![allow(clippy::unwrap_used, clippy::expect_used)]
//! equations (6)-(11) and of the stereo correspondence, with known answers.

use coilpick::calib::StereoRig;
use coilpick::params::Params;
use coilpick::sim::sketch::{self, SketchSpring, SketchStyle};
use coilpick::vision::{Pipeline, SpringKind};

fn detect(
    rig: &StereoRig,
    params: &Params,
    springs: &[SketchSpring],
) -> coilpick::vision::PipelineOutput {
    let style = SketchStyle::default();
    let (l, r) = sketch::draw_pair(rig, &params.vision.spring, springs, &style).unwrap();
    Pipeline::new(rig, params.clone().vision)
        .unwrap()
        .run_full(&l, &r)
        .unwrap()
}

#[test]
fn isolated_springs_are_localised() {
    let rig = StereoRig::paper_env_a();
    // Drawn highlights sit exactly where the pose model puts them: no parallax error to correct.
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    for (theta, phi, height) in [
        (0.0, 0.0, 9.0),
        (0.0, 60.0, 30.0),
        (30.0, -45.0, 20.0),
        (45.0, 80.0, 25.0),
        (88.0, 0.0, 17.0),
    ] {
        let truth = SketchSpring::at(&rig, 20.0, -10.0, height, theta, phi);
        let out = detect(&rig, &params, std::slice::from_ref(&truth));
        let d = &out.detections;
        assert_eq!(
            d.springs.len(),
            1,
            "theta {theta} phi {phi}: {:?} {:?}",
            d.counts,
            out.left.groups
        );
        let s = &d.springs[0];
        let err = ((s.center_mm[0] - truth.center_mm.x).powi(2)
            + (s.center_mm[1] - truth.center_mm.y).powi(2)
            + (s.center_mm[2] - truth.center_mm.z).powi(2))
        .sqrt();
        eprintln!(
            "theta {theta} phi {phi}: err {err:.2} mm, theta {:.1} phi {:.1} h {:.2} kind {:?} {}",
            s.theta_deg, s.phi_deg, s.height_mm, s.kind, s.method
        );
        assert!(err < 2.0, "theta {theta}: centre error {err} mm");
        assert!(
            (s.height_mm - height).abs() < 1.5,
            "theta {theta}: height {}",
            s.height_mm
        );
        assert!(
            (s.theta_deg - theta).abs() < 6.0,
            "theta {theta}: got {}",
            s.theta_deg
        );
        if theta > 80.0 {
            assert_eq!(s.kind, SpringKind::EndFace);
        } else {
            assert_eq!(s.kind, SpringKind::Side);
            let dphi = (s.phi_deg - phi + 90.0).rem_euclid(180.0) - 90.0;
            assert!(dphi.abs() < 3.0, "phi {phi}: got {}", s.phi_deg);
        }
    }
}

/// A 1296 x 964 image with a row of six bright vertical bars 25 px apart, the first at
/// x = 700 - `shift_px`: the left image of a lying spring's highlights, or the right one
/// `shift_px` of parallax away.
fn bars(shift_px: u32) -> image::GrayImage {
    image::GrayImage::from_fn(1296, 964, |x, y| {
        let on_bar = (0..6).any(|i| {
            let cx = 700 + 25 * i;
            (x + shift_px).abs_diff(cx) <= 1 && y.abs_diff(480) <= 8
        });
        image::Luma([if on_bar { 255 } else { 30 }])
    })
}

#[test]
fn known_disparity_gives_the_depth_of_equation_6() {
    let rig = StereoRig::paper_env_a();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    // 296 px puts the row 17 mm under the reference plane, which the plausibility test would
    // drop; this is about equation (6) alone.
    params.vision.pose.max_below_floor_mm = 1e6;
    // A row of 6 highlights in the left image; the right image is the left shifted by d px.
    let left = bars(0);
    for d in [296_u32, 310, 331] {
        let right = bars(d);
        let out = Pipeline::new(&rig, params.clone().vision)
            .unwrap()
            .run_full(&left, &right)
            .unwrap();
        assert_eq!(out.detections.springs.len(), 1, "d = {d}");
        let s = &out.detections.springs[0];
        let expected = 16.0 * 51.0 / (f64::from(d) * 3.45e-3);
        assert!(
            (s.disparity_px - f64::from(d)).abs() < 1e-9,
            "{}",
            s.disparity_px
        );
        assert!(
            (s.surface_depth_mm - expected).abs() < 0.1,
            "d = {d}: {} vs {expected}",
            s.surface_depth_mm
        );
    }
}

#[test]
fn a_spring_higher_than_the_box_allows_is_dropped_with_the_reason() {
    let rig = StereoRig::paper_env_a();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    // Six bars 331 px apart between the images: the highlights of a lying spring 714.5 mm from
    // the cameras, on its top 67.5 mm over the reference plane.
    let (left, right) = (bars(0), bars(331));
    let run = |limit: Option<f64>| {
        let mut params = params.clone();
        params.vision.pose.max_above_floor_mm = limit;
        Pipeline::new(&rig, params.vision)
            .unwrap()
            .run_full(&left, &right)
            .unwrap()
    };
    for limit in [None, Some(75.0)] {
        let out = run(limit);
        assert_eq!(out.detections.springs.len(), 1, "limit {limit:?}");
        assert!(out.rejected.is_empty(), "limit {limit:?}");
        let s = &out.detections.springs[0];
        let top = s.height_mm + 9.0 * s.theta_deg.to_radians().cos();
        assert!((top - 67.5).abs() < 1.0, "{top}");
    }
    let out = run(Some(60.0));
    assert!(out.detections.springs.is_empty());
    assert_eq!(out.rejected.len(), 1);
    let reason = &out.rejected[0].reason;
    assert!(
        reason.contains("above the box") && reason.contains("pose.max_above_floor_mm"),
        "{reason}"
    );
}

#[test]
fn non_ideal_rig_is_rectified_before_detection() {
    let mut rig = StereoRig::paper_env_a();
    let angle: f64 = 0.004;
    rig.right_from_left.rotation = [
        [angle.cos(), 0.0, angle.sin()],
        [0.0, 1.0, 0.0],
        [-angle.sin(), 0.0, angle.cos()],
    ];
    rig.right_from_left.translation_mm = [-51.0, 0.8, 0.3];
    rig.left.distortion = [-0.08, 0.05, 0.0, 0.0, 0.0];
    rig.right.distortion = [-0.06, 0.03, 0.0005, -0.0003, 0.0];
    rig.right.cy_px += 6.0;
    assert!(!rig.is_ideal());
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    let truth = SketchSpring::at(&rig, 10.0, 25.0, 20.0, 20.0, 70.0);
    let out = detect(&rig, &params, std::slice::from_ref(&truth));
    assert_eq!(
        out.detections.springs.len(),
        1,
        "{:?}",
        out.detections.counts
    );
    let pipeline = Pipeline::new(&rig, params.vision).unwrap();
    let (center, axis) = sketch::rectified_truth(&pipeline.rig().rect_from_left, &truth);
    let s = &out.detections.springs[0];
    let err = ((s.center_mm[0] - center.x).powi(2)
        + (s.center_mm[1] - center.y).powi(2)
        + (s.center_mm[2] - center.z).powi(2))
    .sqrt();
    assert!(err < 1.0, "centre error {err} mm");
    let dot = (s.axis[0] * axis.x + s.axis[1] * axis.y + s.axis[2] * axis.z).abs();
    assert!(dot > 0.99, "axis {:?} vs {axis:?}", s.axis);
    // Without rectification (the same images taken as an ideal rig), rows disagree and depth is off.
    let ideal = StereoRig::paper_env_a();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    let unrectified = detect_with(&rig, &ideal, &params, &truth);
    let worse = unrectified.map_or(f64::INFINITY, |c| {
        ((c[0] - center.x).powi(2) + (c[1] - center.y).powi(2) + (c[2] - center.z).powi(2)).sqrt()
    });
    eprintln!("rectified error {err:.3} mm, unrectified {worse:.3} mm");
    assert!(
        worse > 2.0 * err,
        "rectification should matter: {worse} vs {err}"
    );
}

/// Draws with `draw_rig`, detects with `detect_rig`; the first spring's centre, if any.
fn detect_with(
    draw_rig: &StereoRig,
    detect_rig: &StereoRig,
    params: &Params,
    truth: &SketchSpring,
) -> Option<[f64; 3]> {
    let (l, r) = sketch::draw_pair(
        draw_rig,
        &params.vision.spring,
        std::slice::from_ref(truth),
        &SketchStyle::default(),
    )
    .unwrap();
    let d = Pipeline::new(detect_rig, params.clone().vision)
        .unwrap()
        .run(&l, &r)
        .unwrap();
    d.springs.first().map(|s| s.center_mm)
}

#[test]
fn stereo_axis_tells_the_higher_end_and_grasp_follows_fig_18() {
    let rig = StereoRig::paper_env_a();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    for phi in [-60.0, 20.0] {
        let truth = SketchSpring::at(&rig, 15.0, 0.0, 25.0, 35.0, phi);
        let out = detect(&rig, &params, std::slice::from_ref(&truth));
        let s = &out.detections.springs[0];
        assert!(s.axis_sign_known, "phi {phi}");
        let dot = s.axis[0] * truth.axis.x + s.axis[1] * truth.axis.y + s.axis[2] * truth.axis.z;
        assert!(
            dot > 0.99,
            "phi {phi}: axis {:?} vs {:?}",
            s.axis,
            truth.axis
        );
        assert_eq!(s.grasp_mode, coilpick::vision::grasp::GraspMode::HigherEnd);
        // The grasp point is above the centre, toward the higher end.
        let grasp_height = rig.reference_plane.distance_mm - s.grasp_mm[2];
        assert!(
            grasp_height > s.height_mm + 3.0,
            "{grasp_height} vs {}",
            s.height_mm
        );
    }
    let lying = SketchSpring::at(&rig, 15.0, 0.0, 9.0, 0.0, 10.0);
    let s = detect(&rig, &params, std::slice::from_ref(&lying))
        .detections
        .springs[0]
        .clone();
    assert_eq!(s.grasp_mode, coilpick::vision::grasp::GraspMode::Center);
    assert_eq!(s.grasp_mm, s.center_mm);
    let upright = SketchSpring::at(&rig, 15.0, 0.0, 17.0, 89.0, 0.0);
    let s = detect(&rig, &params, std::slice::from_ref(&upright))
        .detections
        .springs[0]
        .clone();
    assert_eq!(s.grasp_mode, coilpick::vision::grasp::GraspMode::EndFace);
    let top_height = 17.0 + 17.0;
    let grasp_height = rig.reference_plane.distance_mm - s.grasp_mm[2];
    assert!(
        (grasp_height - (top_height - 8.0)).abs() < 1.5,
        "{grasp_height}"
    );
}

#[test]
fn pick_order_is_highest_first() {
    let rig = StereoRig::paper_env_a();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    let springs = [
        SketchSpring::at(&rig, -40.0, -40.0, 12.0, 0.0, 10.0),
        SketchSpring::at(&rig, 40.0, 40.0, 45.0, 0.0, -30.0),
        SketchSpring::at(&rig, 40.0, -40.0, 28.0, 0.0, 80.0),
    ];
    let out = detect(&rig, &params, &springs);
    let heights: Vec<f64> = out.detections.springs.iter().map(|s| s.height_mm).collect();
    assert_eq!(heights.len(), 3, "{heights:?}");
    assert!(heights.windows(2).all(|w| w[0] >= w[1]), "{heights:?}");
    assert!((heights[0] - 45.0).abs() < 1.0);
}
