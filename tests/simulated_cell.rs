//! The simulated cell checked for its physics and optics, not just for files appearing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::calib::{RectifiedRig, StereoRig};
use coilpick::params::Params;
use coilpick::sim::physics::{PourSettings, min_clearance_mm, pour};
use coilpick::sim::render::CameraRays;
use coilpick::sim::render::SpringPose;
use coilpick::sim::{Cell, scene};
use coilpick::vision::highlights::HighlightClass;
use coilpick::vision::{Pipeline, binarize, ellipse, grouping, highlights};
use nalgebra::Point3;
use nalgebra::{UnitQuaternion, Vector3};
use opencv::core::{Mat, Point3d, Vector};
use opencv::prelude::*;

fn distorted_rig() -> StereoRig {
    let mut rig = StereoRig::paper_env_a();
    let a: f64 = 0.006;
    rig.right_from_left.rotation = [
        [a.cos(), 0.0, a.sin()],
        [0.0, 1.0, 0.0],
        [-a.sin(), 0.0, a.cos()],
    ];
    rig.right_from_left.translation_mm = [-51.0, 0.6, 0.4];
    rig.left.distortion = [-0.12, 0.08, 0.0004, -0.0003, 0.0];
    rig.right.distortion = [-0.1, 0.05, -0.0002, 0.0001, 0.0];
    rig
}

#[test]
fn a_known_point_projects_where_the_rig_and_opencv_say_in_both_cameras() {
    let rig = distorted_rig();
    let p = Point3::new(42.0, -31.0, 760.0);
    for right in [false, true] {
        let cam = CameraRays::new(&rig, right);
        let uv = cam.project(&p).unwrap();
        // The ray through that pixel passes through the point (distortion undone exactly).
        let dir = cam.direction(uv.x, uv.y);
        let to_p = (p - cam.origin()).normalize();
        assert!(
            dir.dot(&to_p) > 1.0 - 1e-12,
            "right = {right}: ray misses the point"
        );
        // OpenCV's projectPoints agrees with our camera model.
        let (k, local) = if right {
            (&rig.right, rig.right_from_left.apply(&p))
        } else {
            (&rig.left, p)
        };
        let object: Vector<Point3d> =
            Vector::from_slice(&[Point3d::new(local.x, local.y, local.z)]);
        let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
            .unwrap()
            .try_clone()
            .unwrap();
        let m = Mat::from_slice_2d(&[
            [k.fx_px, 0.0, k.cx_px],
            [0.0, k.fy_px, k.cy_px],
            [0.0, 0.0, 1.0],
        ])
        .unwrap();
        let d = Mat::from_slice(&k.distortion).unwrap().try_clone().unwrap();
        let mut image_points: Vector<opencv::core::Point2d> = Vector::new();
        opencv::calib3d::project_points_def(&object, &zero, &zero, &m, &d, &mut image_points)
            .unwrap();
        let cv = image_points.get(0).unwrap();
        assert!(
            (cv.x - uv.x).abs() < 1e-6 && (cv.y - uv.y).abs() < 1e-6,
            "ours {uv:?} vs OpenCV {cv:?}"
        );
    }
}

#[test]
fn poured_springs_settle_in_the_box_deterministically() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = Params::paper().vision.spring;
    let (poses, stats) = pour(&rig, &cell, &spec, 24, 7, &PourSettings::default());
    assert!(stats.settled, "{stats:?}");
    let b = &cell.part_box;
    for p in &poses {
        let height = rig.reference_plane.height_mm(&p.center_mm);
        assert!(height > 0.0 && height < 80.0, "height {height}");
        assert!((p.center_mm.x - b.center_mm[0]).abs() < 0.5 * b.inner_size_mm[0]);
        assert!((p.center_mm.y - b.center_mm[1]).abs() < 0.5 * b.inner_size_mm[1]);
    }
    // Deterministic for a seed.
    let (again, _) = pour(&rig, &cell, &spec, 24, 7, &PourSettings::default());
    assert_eq!(poses, again);
}

fn side_groups(
    image: &image::GrayImage,
    params: &Params,
) -> (highlights::Highlights, Vec<grouping::HighlightGroup>) {
    let (binary, _) = binarize::binarize(image, &params.vision.binarize).unwrap();
    let hs = highlights::extract(&binary, &params.vision.highlights).unwrap();
    let groups = grouping::group(&hs, &params.vision.grouping);
    (hs, groups)
}

#[test]
fn a_lying_spring_shows_one_highlight_per_turn_at_the_pitch() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::paper();
    let (pose, blocks) = scene::single(
        &rig,
        &cell,
        &params.vision.spring,
        cell.part_box.center_mm,
        0.0,
        0.0,
        0.3,
    );
    let r = scene::render_scene(
        &rig,
        &cell,
        &params.vision.spring,
        &[pose],
        &blocks,
        "single",
        3,
    )
    .unwrap();
    let (_, groups) = side_groups(&r.left, &params);
    // The tops of the turns: the longest group, one highlight per turn.
    let top = groups
        .iter()
        .max_by_key(|g| g.members.len())
        .expect("a group");
    assert!(top.members.len() >= 5, "{} highlights", top.members.len());
    // Turn tops are one pitch apart; seen from 782 - 18 mm.
    let expected_px =
        params.vision.spring.pitch_mm * rig.left.fx_px / (rig.reference_plane.distance_mm - 18.0);
    assert!(
        (top.spacing_px - expected_px).abs() < 0.05 * expected_px,
        "{} vs {expected_px}",
        top.spacing_px
    );
    // The group runs along the axis (phi = 0: image x).
    assert!(
        top.direction_rad.abs() < 3f64.to_radians(),
        "{}",
        top.direction_rad.to_degrees()
    );
}

#[test]
fn an_upright_spring_shows_a_ring() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::paper();
    let (pose, blocks) = scene::single(
        &rig,
        &cell,
        &params.vision.spring,
        cell.part_box.center_mm,
        90.0,
        0.0,
        0.0,
    );
    let r = scene::render_scene(
        &rig,
        &cell,
        &params.vision.spring,
        &[pose],
        &blocks,
        "single",
        4,
    )
    .unwrap();
    let (binary, _) = binarize::binarize(&r.left, &params.vision.binarize).unwrap();
    let hs = highlights::extract(&binary, &params.vision.highlights).unwrap();
    assert_eq!(
        hs.count(HighlightClass::EndFace),
        1,
        "{:?}",
        hs.items.iter().map(|h| h.area_px).collect::<Vec<_>>()
    );
    let faces = ellipse::fit_end_faces(&hs, &params.vision.ellipse).unwrap();
    let face = &faces[0];
    // A ring: the lit area is much less than the filled disc.
    let h = &hs.items[face.highlight];
    assert!(
        h.lit_area_px < 0.6 * h.area_px,
        "lit {} of {}",
        h.lit_area_px,
        h.area_px
    );
    let expected = 9.0 * rig.left.fx_px / (rig.reference_plane.distance_mm - 34.0);
    assert!(
        (face.semi_major_px - expected).abs() < 0.05 * expected,
        "{} vs {expected}",
        face.semi_major_px
    );
    assert!(face.semi_minor_px / face.semi_major_px > 0.9);
}

#[test]
fn highlight_parallax_differs_from_the_surface_as_convex_mirror_optics_predict() {
    // A polished wire is a convex mirror: the light's reflection sits behind the surface, by
    // about half the radius of curvature along the baseline. Along the axis (phi = 0) that is
    // the wire's radius (1 mm); across the axis (phi = 90) the coil's (about 9 mm). So the
    // highlights read farther than the top of the spring, and more so at phi = 90.
    let rig = StereoRig::paper_env_a();
    let rect = RectifiedRig::new(&rig).unwrap();
    let cell = Cell::paper();
    let mut params = Params::paper();
    params.vision.pose.apply_parallax_correction = false;
    let mut deficit = Vec::new();
    for phi in [0.0, 90.0] {
        let (pose, blocks) = scene::single(
            &rig,
            &cell,
            &params.vision.spring,
            cell.part_box.center_mm,
            0.0,
            phi,
            0.2,
        );
        let r = scene::render_scene(
            &rig,
            &cell,
            &params.vision.spring,
            &[pose],
            &blocks,
            "single",
            5,
        )
        .unwrap();
        let d = Pipeline::new(&rig, params.clone().vision)
            .unwrap()
            .run(&r.left, &r.right)
            .unwrap();
        let s = d
            .springs
            .iter()
            .max_by(|a, b| a.height_mm.total_cmp(&b.height_mm))
            .expect("a spring");
        let top_disparity = rect
            .disparity_px(rig.reference_plane.distance_mm - params.vision.spring.outer_diameter_mm);
        deficit.push(top_disparity - s.disparity_px);
    }
    assert!(
        deficit[0] > 0.0,
        "phi 0: highlights should read behind the top: {deficit:?}"
    );
    assert!(
        deficit[1] > deficit[0] + 0.3,
        "phi 90 should read farther than phi 0: {deficit:?}"
    );
}

#[test]
fn clearance_between_springs_is_measured_right() {
    // Two lying springs side by side: 1 mm apart when their axes are OD + 1 mm apart (a little
    // more where the rendered polyline's chords cut inside the helix), crossing when closer.
    let spec = Params::paper().vision.spring;
    let segments = Cell::paper().render.segments_per_turn;
    let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    let at = |y: f64| SpringPose {
        center_mm: Point3::new(0.0, y, 700.0),
        rotation: q,
    };
    let apart = min_clearance_mm(&spec, segments, &[at(0.0), at(19.0)]);
    assert!((apart - 1.0).abs() < 0.3, "{apart}");
    // Where the cut ends overlap the depth reads at most a wire radius.
    assert!(min_clearance_mm(&spec, segments, &[at(0.0), at(15.0)]) < -0.9);
}

#[test]
fn no_two_settled_springs_interpenetrate() {
    // A 45-spring pile, five layers poured (this seed -0.003 mm, -0.038 mm at worst over seeds
    // 1 to 30; about 2 s in the dev profile), measured on the rendered wire. Tolerance 0.05 mm, a fortieth of the wire
    // diameter: rapier's contacts are soft, and under the weight of the layers above a contact
    // keeps a few hundredths of a millimetre of penetration (its allowed linear error is 0.05 mm
    // here). Along the helix the colliders are the rendered capsules exactly; at the ground ends
    // they are up to 0.04 mm larger, which can only widen the gap there. Before the physics ran
    // in millimetres such piles reached -2 mm: wires crossed right through each other.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = Params::paper().vision.spring;
    let (poses, stats) = pour(&rig, &cell, &spec, 45, 5, &PourSettings::default());
    assert!(stats.settled, "{stats:?}");
    let clearance = min_clearance_mm(&spec, cell.render.segments_per_turn, &poses);
    assert!(
        clearance >= -0.05,
        "springs interpenetrate by {:.3} mm",
        -clearance
    );
}

#[test]
fn the_inside_of_a_steep_spring_is_not_taken_for_a_spring() {
    // Pile 23 (as `coilpick sim --seed 23` pours it): an inclined spring shows the inside of its far
    // wall down its open end, a row of highlights parallel to its axis. Those highlights are
    // hollow toward the spring's lower end, where the outside's are hollow toward the higher end,
    // and that is what tells them apart.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::simulated_cell().unwrap();
    let (scene, _) = scene::render_pile(&rig, &cell, &params.vision.spring, 45, 23).unwrap();
    let judge = |params: &Params| {
        let pipeline = Pipeline::new(&rig, params.clone().vision).unwrap();
        let detections = pipeline.run(&scene.left, &scene.right).unwrap();
        let judged = coilpick::eval::score(&detections, &scene.truth.springs, [0.0, 0.0, 1.0]);
        let false_ones = detections.springs.len() - judged.matches.len();
        (judged.matches.len(), false_ones)
    };
    let mut without = params.clone();
    without.vision.pose.reject_inner_wall = false;
    let (found_without, false_without) = judge(&without);
    let (found, false_ones) = judge(&params);
    assert!(false_without >= 1, "the render shows no inner wall");
    assert_eq!(false_ones, 0, "false detections remain");
    assert_eq!(
        found, found_without,
        "a real spring was dropped as an inner wall"
    );
    // The workbench's explanation of the group says why it gave no spring.
    let out = Pipeline::new(&rig, params.clone().vision)
        .unwrap()
        .run_full(&scene.left, &scene.right)
        .unwrap();
    let wall = out
        .rejected
        .iter()
        .find(|r| r.reason.starts_with("inner wall"))
        .expect("an inner wall among the rejected");
    let notes = &coilpick::vision::explain::group(
        &out,
        &params.vision,
        coilpick::vision::explain::Side::Left,
        wall.spring.left.source_id,
    )[0]
    .notes;
    assert!(
        notes.iter().any(|n| n.contains("no spring: inner wall")),
        "{notes:?}"
    );
}

/// The error of the detected centre along the true axis, mm, for the detection nearest the truth.
fn along_axis_error_mm(
    detections: &coilpick::vision::Detections,
    truth: &scene::SpringTruth,
) -> Option<(f64, Option<f64>)> {
    let t = Vector3::from(truth.center_mm);
    let axis = Vector3::from(truth.axis);
    detections
        .springs
        .iter()
        .map(|s| (Vector3::from(s.center_mm) - t, s.ends_shift_mm))
        .filter(|(e, _)| e.norm() < 8.0)
        .min_by(|a, b| a.0.norm().total_cmp(&b.0.norm()))
        .map(|(e, shift)| (e.dot(&axis), shift))
}

#[test]
fn the_silhouette_ends_place_a_lying_spring_along_its_axis() {
    // The highlights, one per turn top, put the centre anywhere within about half a pitch along
    // the axis, depending on how the spring is turned about it; its two ends against the floor
    // do not.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::simulated_cell().unwrap();
    let mut highlights_only = params.clone();
    highlights_only.vision.pose.refine_ends = false;
    let (with, without) = (
        Pipeline::new(&rig, params.clone().vision).unwrap(),
        Pipeline::new(&rig, highlights_only.vision).unwrap(),
    );
    let mut worst_without: f64 = 0.0;
    for spin in [0.3, 1.9, 3.5, 5.0] {
        let at = [
            cell.part_box.center_mm[0] + 20.0,
            cell.part_box.center_mm[1] - 10.0,
        ];
        let (pose, blocks) = scene::single(&rig, &cell, &params.vision.spring, at, 0.0, 30.0, spin);
        let r = scene::render_scene(
            &rig,
            &cell,
            &params.vision.spring,
            &[pose],
            &blocks,
            "single",
            9,
        )
        .unwrap();
        let truth = &r.truth.springs[0];
        let (err, shift) =
            along_axis_error_mm(&with.run(&r.left, &r.right).unwrap(), truth).expect("found");
        assert!(shift.is_some(), "spin {spin}: the ends were not used");
        assert!(err.abs() < 0.4, "spin {spin}: {err:+.2} mm along the axis");
        let (plain, none) =
            along_axis_error_mm(&without.run(&r.left, &r.right).unwrap(), truth).expect("found");
        assert!(none.is_none());
        worst_without = worst_without.max(plain.abs());
    }
    assert!(
        worst_without > 0.8,
        "the highlights alone placed every spin within {worst_without:.2} mm"
    );
}

#[test]
fn a_spring_whose_end_meets_a_wall_keeps_its_highlight_centre() {
    // Against the wall there is no uniform background beyond that end: the silhouette cannot say
    // where the spring ends, and the highlights' centre stands.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::simulated_cell().unwrap();
    let wall_x = cell.part_box.center_mm[0] + 0.5 * cell.part_box.inner_size_mm[0];
    let at = [
        wall_x - 0.5 * params.vision.spring.free_length_mm - 1.0,
        cell.part_box.center_mm[1],
    ];
    let (pose, blocks) = scene::single(&rig, &cell, &params.vision.spring, at, 0.0, 0.0, 1.2);
    let r = scene::render_scene(
        &rig,
        &cell,
        &params.vision.spring,
        &[pose],
        &blocks,
        "single",
        10,
    )
    .unwrap();
    let detections = Pipeline::new(&rig, params.vision)
        .unwrap()
        .run(&r.left, &r.right)
        .unwrap();
    let (_, shift) = along_axis_error_mm(&detections, &r.truth.springs[0]).expect("found");
    assert_eq!(shift, None);
}

#[test]
fn a_spring_standing_on_the_floor_is_found_vertical_and_one_on_a_pedestal_as_measured() {
    // Upright springs at four places in the box: the rim's triangulation alone tilts their
    // axes by a few degrees at random, which moves the axis midpoint half a free length
    // times that sideways. Standing on the floor, they are vertical.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = Params::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/paper-spring-sim.json"
    )))
    .unwrap();
    let mut free = params.clone();
    free.vision.pose.stand_max_tilt_deg = 0.0;
    let [cx, cy] = cell.part_box.center_mm;
    let mut worst_free_deg: f64 = 0.0;
    // Sums of the horizontal errors on the floor, standing and as measured.
    let mut sums = [0.0; 2];
    for (k, (dx, dy, lift)) in [
        (-35.0, 25.0, 0.0),
        (30.0, -25.0, 0.0),
        (10.0, 40.0, 0.0),
        (-30.0, -30.0, 10.0),
    ]
    .into_iter()
    .enumerate()
    {
        let (pose, blocks) = scene::single_raised(
            &rig,
            &cell,
            &params.vision.spring,
            [cx + dx, cy + dy],
            90.0,
            0.0,
            0.0,
            lift,
        );
        let r = scene::render_scene(
            &rig,
            &cell,
            &params.vision.spring,
            &[pose],
            &blocks,
            "single",
            11 + k as u64,
        )
        .unwrap();
        let detect = |p: &Params| {
            let pipeline = Pipeline::new(&rig, p.clone().vision).unwrap();
            let d = pipeline.run(&r.left, &r.right).unwrap();
            let judged =
                coilpick::eval::score(&d, &r.truth.springs, pipeline.rig().reference_plane.normal);
            assert_eq!(
                judged.matches.len(),
                1,
                "spring {k}: {} found",
                judged.matches.len()
            );
            judged.matches[0].clone()
        };
        let (standing, measured) = (detect(&params), detect(&free));
        worst_free_deg = worst_free_deg.max(measured.axis_deg);
        if lift == 0.0 {
            assert!(
                standing.axis_deg < 0.01,
                "spring {k}: {}",
                standing.axis_deg
            );
            assert!(
                standing.horizontal_mm < 0.7,
                "spring {k}: {}",
                standing.horizontal_mm
            );
            eprintln!(
                "spring {k}: horizontal {:.2} mm standing, {:.2} mm as measured ({:.1} deg)",
                standing.horizontal_mm, measured.horizontal_mm, measured.axis_deg
            );
            sums[0] += standing.horizontal_mm;
            sums[1] += measured.horizontal_mm;
        } else {
            // On a 10 mm pedestal its face is not a free length over the floor: left alone.
            assert_eq!(standing.axis_deg, measured.axis_deg, "spring {k}");
        }
    }
    // The constraint has something to correct, and it corrects it.
    assert!(worst_free_deg > 0.5, "{worst_free_deg}");
    assert!(sums[0] < sums[1], "{sums:?}");
}

/// `presets/paper-spring-sim-weighted.json`: the optics model and what builds on it.
fn weighted_preset() -> Params {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    Params::load(&dir.join("paper-spring-sim-weighted.json")).unwrap()
}

/// Azimuth difference between two axes' horizontal directions, degrees in [0, 90] (an axis and
/// its reverse are the same line).
fn azimuth_error_deg(a: &Vector3<f64>, b: &Vector3<f64>, up: &Vector3<f64>) -> f64 {
    let flat = |v: &Vector3<f64>| (v - up * v.dot(up)).normalize();
    let c = flat(a).dot(&flat(b)).abs().min(1.0);
    c.acos().to_degrees()
}

#[test]
fn fitting_the_mirror_points_finds_a_steep_springs_axis() {
    // On a steep spring each turn's mirror point sits where the view meets the coil, which
    // perspective moves from turn to turn: the highlights' image line is not the axis' image,
    // and off the middle of the view its direction is several degrees off. Moving the pose until
    // the modelled mirror points land on the highlights in both images finds it.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let fitted = weighted_preset();
    let mut unfitted = fitted.clone();
    unfitted.vision.pose.fit_mirror_points = false;
    assert!(fitted.vision.pose.fit_mirror_points);
    let (with, without) = (
        Pipeline::new(&rig, fitted.clone().vision).unwrap(),
        Pipeline::new(&rig, unfitted.vision).unwrap(),
    );
    let up = RectifiedRig::new(&rig)
        .unwrap()
        .reference_plane
        .normal_vector();
    let mut worst_without: f64 = 0.0;
    for (dx, dy, theta, phi, spin) in [
        (32.0, 13.0, 67.0, -65.0, 2.0),
        (-30.0, 20.0, 70.0, 50.0, 4.5),
        (25.0, -25.0, 62.0, 20.0, 0.7),
    ] {
        let at = [
            cell.part_box.center_mm[0] + dx,
            cell.part_box.center_mm[1] + dy,
        ];
        let (pose, blocks) =
            scene::single(&rig, &cell, &fitted.vision.spring, at, theta, phi, spin);
        let r = scene::render_scene(
            &rig,
            &cell,
            &fitted.vision.spring,
            &[pose],
            &blocks,
            "single",
            11,
        )
        .unwrap();
        let truth = &r.truth.springs[0];
        let t_axis = Vector3::from(truth.axis);
        let t_center = Vector3::from(truth.center_mm);
        let errors = |pipeline: &Pipeline| {
            let d = pipeline.run(&r.left, &r.right).unwrap();
            let s = d
                .springs
                .iter()
                .min_by(|a, b| {
                    let da = (Vector3::from(a.center_mm) - t_center).norm();
                    let db = (Vector3::from(b.center_mm) - t_center).norm();
                    da.total_cmp(&db)
                })
                .expect("found");
            let e = Vector3::from(s.center_mm) - t_center;
            let across = (e - t_axis * e.dot(&t_axis)).norm();
            (
                azimuth_error_deg(&Vector3::from(s.axis), &t_axis, &up),
                across,
                s.mirror_fit_rms_px,
            )
        };
        let (azimuth, across, rms) = errors(&with);
        let (azimuth_plain, across_plain, none) = errors(&without);
        println!(
            "theta {theta} phi {phi}: azimuth {azimuth:.2} (without {azimuth_plain:.2}) deg, \
             across {across:.2} (without {across_plain:.2}) mm, rms {rms:?} px"
        );
        assert!(
            rms.is_some_and(|px| px < 0.5),
            "theta {theta}: fit rms {rms:?}"
        );
        assert!(none.is_none());
        assert!(
            azimuth < 2.0,
            "theta {theta} phi {phi}: azimuth off by {azimuth:.2} deg"
        );
        assert!(
            across < 0.6,
            "theta {theta} phi {phi}: {across:.2} mm off the axis"
        );
        worst_without = worst_without.max(azimuth_plain);
    }
    assert!(
        worst_without > 4.0,
        "without the fit every azimuth was within {worst_without:.2} deg"
    );
}

#[test]
fn the_end_turns_place_a_steep_spring_along_its_axis() {
    // A steep spring's silhouette ends overlap its body, and its highlights place it along the
    // axis only to half a pitch (which turns they are on depends on how it is turned). The
    // closed end turns' highlights, closer together and farther round the coil, tell which.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = weighted_preset();
    assert!(params.vision.pose.refine_end_turns);
    let mut plain = params.clone();
    plain.vision.pose.refine_end_turns = false;
    let (with, without) = (
        Pipeline::new(&rig, params.clone().vision).unwrap(),
        Pipeline::new(&rig, plain.vision).unwrap(),
    );
    let (mut sum_with, mut sum_without, mut used) = (0.0, 0.0, 0);
    let spins = [0.4, 1.6, 2.8, 4.0, 5.2];
    for spin in spins {
        let at = [
            cell.part_box.center_mm[0] + 15.0,
            cell.part_box.center_mm[1] - 10.0,
        ];
        let (pose, blocks) =
            scene::single(&rig, &cell, &params.vision.spring, at, 66.0, 40.0, spin);
        let r = scene::render_scene(
            &rig,
            &cell,
            &params.vision.spring,
            &[pose],
            &blocks,
            "single",
            12,
        )
        .unwrap();
        let truth = &r.truth.springs[0];
        let d = with.run(&r.left, &r.right).unwrap();
        let (err, _) = along_axis_error_mm(&d, truth).expect("found");
        let shifted = d.springs.iter().any(|s| s.end_turns_shift_mm.is_some());
        let (plain_err, _) =
            along_axis_error_mm(&without.run(&r.left, &r.right).unwrap(), truth).expect("found");
        println!(
            "spin {spin}: {err:+.2} mm (without {plain_err:+.2} mm), end turns used: {shifted}"
        );
        used += usize::from(shifted);
        sum_with += err.abs();
        sum_without += plain_err.abs();
    }
    let n = spins.len() as f64;
    println!(
        "mean {:.2} mm, without {:.2} mm",
        sum_with / n,
        sum_without / n
    );
    assert!(
        used >= 3,
        "the end turns were used for {used} of {} spins",
        spins.len()
    );
    assert!(
        sum_with < 0.6 * sum_without,
        "mean {:.2} mm along the axis, {:.2} mm without the end turns",
        sum_with / n,
        sum_without / n
    );
}
