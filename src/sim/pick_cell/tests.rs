//! Tests of the simulated cell's judgement, guarded descents, touch-offs and pushes.

use super::*;
use crate::pick::planner::{NoGrasp, Planner};
use crate::pick::push::{
    STALL_LAG_MM, nudge_direction, plan_nudge, plan_nudge_of, plan_slide, plan_stir, slide_sense,
};
use crate::pick::surface::{SurfaceEvidence, dense_obstacles};
use crate::pick::trial::STIR_MAX_FORCE_N;

use crate::vision::grasp::GraspMode;

/// A cell with one spring lying on the floor along x at (x, y), and a planner that knows
/// it exactly.
fn one_lying(x: f64, y: f64) -> (SimPickCell, Planner) {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let r = 0.5 * spec.outer_diameter_mm;
    let frame = CellFrame::new(&rig, &cell.part_box);
    let center = Point3::new(x, y, r);
    // Local z (the axis) along cell x.
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
    let pose = physics::to_camera_pose(&frame, &center, &q);
    let g = GripperConfig::default();
    let box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
    let target = Target {
        detection: 0,
        center,
        axis: Vector3::x(),
        grasp: center,
        mode: GraspMode::Center,
        theta_deg: 0.0,
    };
    (box_, Planner::new(&cell.part_box, &spec, &g, vec![target]))
}

#[test]
fn an_exact_grasp_holds_the_spring_and_offsets_fail_with_their_cause() {
    let (box_, planner) = one_lying(0.0, 0.0);
    let g = GripperConfig::default();
    let plan = planner.plan(0).unwrap();
    let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
    assert_eq!(j.result, Ok(0));
    // 5 mm sideways: a finger (2.5 mm clearance) lands on the wire.
    let mut off = plan.frame;
    off.grasp += plan.frame.closing * 5.0;
    let j = box_.judge(&off, plan.opening_mm, g.approach_distance_mm);
    assert!(
        matches!(&j.result, Err(PickFailure { cause: Cause::MissedGrasp, detail: d }) if d.contains("landed")),
        "{:?}",
        j.result
    );
    assert_eq!(j.touched, vec![0]);
    // 8 mm too high: the fingertips close above the axis.
    let mut high = plan.frame;
    high.grasp.z += 8.0;
    let j = box_.judge(&high, plan.opening_mm, g.approach_distance_mm);
    assert!(
        matches!(&j.result, Err(PickFailure { cause: Cause::MissedGrasp, detail: d }) if d.contains("no spring")),
        "{:?}",
        j.result
    );
    // Beyond the spring's end along its axis: nothing between the fingers.
    let mut beyond = plan.frame;
    beyond.grasp.x += 25.0;
    let j = box_.judge(&beyond, plan.opening_mm, g.approach_distance_mm);
    assert!(
        matches!(
            j.result,
            Err(PickFailure {
                cause: Cause::MissedGrasp,
                ..
            })
        ),
        "{:?}",
        j.result
    );
}

#[test]
fn the_papers_grasp_beside_a_wall_hits_it_and_the_planned_one_does_not() {
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let hy = 0.5 * cell.part_box.inner_size_mm[1];
    // Lying along x 8 mm from the +y wall.
    let (box_, planner) = one_lying(0.0, hy - 0.5 * spec.outer_diameter_mm - 8.0);
    let g = GripperConfig::default();
    let paper = planner.paper_grasp(0).unwrap();
    let j = box_.judge(&paper.frame, paper.opening_mm, g.approach_distance_mm);
    assert!(
        matches!(
            j.result,
            Err(PickFailure {
                cause: Cause::BoxWall,
                ..
            })
        ),
        "{:?}",
        j.result
    );
    let plan = planner.plan(0).expect("a tilted approach clears the wall");
    assert!(plan.frame.tilt_deg() > 1.0);
    let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
    assert_eq!(j.result, Ok(0), "tilt {}", plan.frame.tilt_deg());
}

/// Two springs lying along x: the target at the origin with its axis `lift_mm` above a
/// spring radius (as if resting on something), a neighbour on the floor at `dy`.
fn target_over_neighbour(lift_mm: f64, dy: f64) -> SimPickCell {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let r = 0.5 * spec.outer_diameter_mm;
    let frame = CellFrame::new(&rig, &cell.part_box);
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
    let poses = vec![
        physics::to_camera_pose(&frame, &Point3::new(0.0, 0.0, r + lift_mm), &q),
        physics::to_camera_pose(&frame, &Point3::new(0.0, dy, r), &q),
    ];
    SimPickCell::new(&rig, &cell, &spec, &GripperConfig::default(), poses)
}

#[test]
fn a_guarded_descent_stops_on_a_neighbour_and_closes_only_when_low_enough() {
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let r = 0.5 * spec.outer_diameter_mm;
    let opening = g.opening_mm(spec.outer_diameter_mm).unwrap();
    // The neighbour right under the finger on the -y side.
    let finger_y = -(0.5 * opening + 0.5 * g.finger_thickness_mm);
    // Fingertips `tip_depth_mm` below the target's axis meet the neighbour's top (2 r)
    // this far short of the grasp: 2 r - (r + lift - tip_depth).
    for short_expected in [2.0, 6.0] {
        let lift = r + g.tip_depth_mm - short_expected;
        let cell = target_over_neighbour(lift, finger_y);
        let frame =
            ToolFrame::new(Point3::new(0.0, 0.0, r + lift), Vector3::y(), -Vector3::z()).unwrap();
        let (short, part, kind) = cell
            .first_contact(&frame, opening, g.approach_distance_mm)
            .expect("the finger meets the neighbour");
        assert_eq!(kind, ObstacleKind::Spring(1));
        assert_eq!(part, GripperPart::FingerMinus);
        assert!(
            (short - short_expected).abs() < 0.3,
            "{short} vs {short_expected}"
        );
        let stopped = ToolFrame {
            grasp: frame.grasp - frame.approach * short,
            ..frame
        };
        let j = cell.judge_guarded(
            &stopped,
            opening,
            g.approach_distance_mm,
            (short, part, kind),
        );
        if short <= g.guard_close_within_mm {
            assert_eq!(j.result, Ok(0), "{short}: {:?}", j.result);
        } else {
            assert!(
                matches!(&j.result, Err(PickFailure { cause: Cause::Neighbour, detail: d }) if d.contains("stopped")),
                "{short}: {:?}",
                j.result
            );
            assert!(j.touched.is_empty(), "a guarded stop pushes nothing");
        }
        // Unguarded, the same descent runs into the neighbour.
        let j = cell.judge(&frame, opening, g.approach_distance_mm);
        assert!(
            matches!(
                j.result,
                Err(PickFailure {
                    cause: Cause::Neighbour,
                    ..
                })
            ),
            "{short}: {:?}",
            j.result
        );
    }
    // Nothing in the way: no contact.
    let cell = target_over_neighbour(0.0, 60.0);
    let frame = ToolFrame::new(Point3::new(0.0, 0.0, r), Vector3::y(), -Vector3::z()).unwrap();
    assert_eq!(
        cell.first_contact(&frame, opening, g.approach_distance_mm),
        None
    );
}

#[test]
fn a_touch_off_stops_on_the_top_of_a_lying_spring_and_reaches_the_floor_beside_it() {
    let spec = SpringSpec::paper();
    // The face rests on the turns' tops; the axis is a coil radius lower.
    let (box_, planner) = one_lying(0.0, 0.0);
    let axis = box_
        .touch_off_axis_height_mm(&planner.targets()[0])
        .expect("it touches the spring");
    let r = 0.5 * spec.outer_diameter_mm;
    assert!((axis - r).abs() < 0.1, "{axis}");
    // Where nothing was: no height, and why.
    let mut empty = planner.targets()[0].clone();
    empty.center = Point3::new(50.0, 40.0, r);
    assert_eq!(
        box_.touch_off_axis_height_mm(&empty),
        Err(TouchOffMiss::Touched("box floor".to_owned()))
    );
    empty.center.z = 60.0;
    assert_eq!(
        box_.touch_off_axis_height_mm(&empty),
        Err(TouchOffMiss::NoContact)
    );
}

#[test]
fn the_dense_surface_keeps_the_fingers_off_a_spring_the_detector_missed() {
    // Two springs lying side by side along x, 4 mm of air between their coils; the
    // planner knows only the first (the detector missed the second, and no highlight of
    // it is given). The vertical grasp across the first puts a finger into the second.
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let r = 0.5 * spec.outer_diameter_mm;
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
    let poses: Vec<SpringPose> = [0.0, 2.0 * r + 4.0]
        .iter()
        .map(|y| physics::to_camera_pose(&frame, &Point3::new(0.0, *y, r), &q))
        .collect();
    let box_ = SimPickCell::new(&rig, &cell, &spec, &g, poses);
    let known = Target {
        detection: 0,
        center: Point3::new(0.0, 0.0, r),
        axis: Vector3::x(),
        grasp: Point3::new(0.0, 0.0, r),
        mode: GraspMode::Center,
        theta_deg: 0.0,
    };
    let blind = Planner::new(&cell.part_box, &spec, &g, vec![known.clone()]);
    let plan = blind
        .plan(0)
        .expect("without the neighbour the grasp is free");
    let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
    assert_eq!(j.hit, Some(1), "{:?}", j.result);

    // The surface, measured from the rendered pair, shows the neighbour.
    let (left, right) = box_.render(5);
    let pipeline = Pipeline::new(&rig, Params::simulated_cell().unwrap().vision).unwrap();
    let output = pipeline.run_full(&left, &right).unwrap();
    let surface = dense_obstacles(
        &output,
        pipeline.rig(),
        &frame,
        &cell.part_box,
        &spec,
        std::slice::from_ref(&known),
    )
    .unwrap();
    let on_neighbour = surface
        .iter()
        .filter(|p| (p.y - (2.0 * r + 4.0)).abs() <= r + 1.0 && p.x.abs() <= 18.0)
        .count();
    assert!(on_neighbour >= 20, "{on_neighbour} of {}", surface.len());
    let seeing = Planner::new(&cell.part_box, &spec, &g, vec![known])
        .with_surface(&surface, &[SurfaceEvidence::default()]);
    match seeing.plan(0) {
        Ok(plan) => {
            let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
            assert_eq!(j.hit, None, "{:?}", j.result);
            assert_eq!(j.result, Ok(0));
        }
        // (What happens here: every approach keeps a finger in the 4 mm gap.)
        Err(e) => assert!(matches!(e, NoGrasp::Blocked { .. }), "{e}"),
    }
}

#[test]
fn a_touch_off_reads_an_inclined_axis_over_the_detected_centre_whatever_the_turns_phase() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let frame = CellFrame::new(&rig, &cell.part_box);
    for (theta_deg, spin_deg) in [
        (20.0_f64, 0.0_f64),
        (40.0, 0.0),
        (40.0, 100.0),
        (55.0, 230.0),
    ] {
        let theta = theta_deg.to_radians();
        // The axis rises along +x; the spring floats (the touch-off has no physics).
        let axis = Vector3::new(theta.cos(), 0.0, theta.sin());
        let center = Point3::new(0.0, 0.0, 30.0);
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap()
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin_deg.to_radians());
        let pose = physics::to_camera_pose(&frame, &center, &q);
        let box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
        // Detected 2 mm up the axis and 1 mm beside it: the axis' height over that
        // point is 30 + 2 sin theta.
        let detected = center + axis * 2.0 + Vector3::y();
        let target = Target {
            detection: 0,
            center: detected,
            axis,
            grasp: detected,
            mode: GraspMode::Center,
            theta_deg,
        };
        let h = box_
            .touch_off_axis_height_mm(&target)
            .expect("it touches the spring");
        let truth = 30.0 + 2.0 * theta.sin();
        assert!(
            (h - truth).abs() < 0.15,
            "theta {theta_deg}, spin {spin_deg}: {h} against {truth}"
        );
    }
}

#[test]
fn stirring_pushes_the_springs_in_its_way_and_leaves_the_pile_sound() {
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let cell = Cell::paper();
    let r = 0.5 * spec.outer_diameter_mm;
    // Two springs lying along y across the sweep's line (y = 0, along +x).
    let rig = StereoRig::paper_env_a();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
    let poses: Vec<SpringPose> = [-20.0, 25.0]
        .iter()
        .map(|x| physics::to_camera_pose(&frame, &Point3::new(*x, 0.0, r), &q))
        .collect();
    let mut box_ = SimPickCell::new(&rig, &cell, &spec, &g, poses);
    let before = box_.centers_in_cell();
    let steel: Vec<Point3<f64>> = before.iter().map(|c| c + Vector3::z() * r).collect();
    let mut plan = plan_stir(&cell.part_box, &spec, &g, &steel, 0, 3.0, &[]).unwrap();
    // The sweep starts next to the -x wall, where nothing lies: the descent is not stopped.
    plan.entry_tip_mm = box_.stir_entry_mm(&plan);
    assert!(
        (plan.entry_tip_mm - plan.tip_height_mm).abs() < 1e-9,
        "{plan:?}"
    );
    assert!((plan.tip_height_mm - r).abs() < 1e-9);
    box_.stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)));
    let after = box_.centers_in_cell();
    let (hx, hy) = (
        0.5 * cell.part_box.inner_size_mm[0],
        0.5 * cell.part_box.inner_size_mm[1],
    );
    for (b, a) in before.iter().zip(&after) {
        assert!(a.x - b.x > 5.0, "pushed along the sweep: {b} -> {a}");
        assert!(
            a.x.abs() < hx && a.y.abs() < hy && a.z > 0.0,
            "in the box: {a}"
        );
    }
    let gap = physics::min_clearance_mm(&spec, cell.render.segments_per_turn, box_.poses());
    assert!(gap > -0.2, "the springs interpenetrate by {gap} mm");
}

#[test]
fn a_force_limited_stir_rides_over_springs_jammed_against_a_wall_without_pressing_them_together() {
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let cell = Cell::paper();
    let rig = StereoRig::paper_env_a();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let r = 0.5 * spec.outer_diameter_mm;
    let hx = 0.5 * cell.part_box.inner_size_mm[0];
    let hy = 0.5 * cell.part_box.inner_size_mm[1];
    // Two springs lying along y side by side against the +x wall.
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
    let poses: Vec<SpringPose> = [hx - r - 0.3, hx - 3.0 * r - 0.9]
        .iter()
        .map(|x| physics::to_camera_pose(&frame, &Point3::new(*x, 0.0, r), &q))
        .collect();
    let above = cell.part_box.wall_height_mm + 10.0;
    // The fingers pushed at the springs' mid-height right into the wall.
    let path = |max_force_n| StirPath {
        yaw_rad: 0.0,
        boxes_mm: vec![(
            [0.0, 0.0, 0.5 * g.finger_length_mm],
            [
                g.finger_thickness_mm,
                0.5 * g.finger_width_mm,
                0.5 * g.finger_length_mm,
            ],
        )],
        path_mm: vec![
            Point3::new(hx - 80.0, 0.0, above),
            Point3::new(hx - 80.0, 0.0, r),
            Point3::new(hx - 4.0, 0.0, r),
            Point3::new(hx - 4.0, 0.0, above),
        ],
        speed_mm_s: 100.0,
        max_force_n,
        stall_lag_mm: STALL_LAG_MM,
    };
    let gap = |b: &SimPickCell| {
        physics::min_clearance_mm(&spec, cell.render.segments_per_turn, b.poses())
    };
    let in_box = |b: &SimPickCell| {
        b.centers_in_cell()
            .iter()
            .all(|c| c.x.abs() < hx && c.y.abs() < hy && c.z > 0.0 && c.z < 3.0 * r)
    };
    // Both still lying side by side on the floor.
    let on_floor = |b: &SimPickCell| b.centers_in_cell().iter().all(|c| c.z < 1.5 * r);
    // As hard as it takes: the tool forces the springs through each other or the wall,
    // or squeezes one out of the jam on top of the other.
    let mut hard = SimPickCell::new(&rig, &cell, &spec, &g, poses.clone());
    hard.stir(&path(None)).expect("springs in the box");
    assert!(
        !in_box(&hard) || gap(&hard) < -0.2 || !on_floor(&hard),
        "the jam is real: {:?}, gap {} mm",
        hard.centers_in_cell(),
        gap(&hard)
    );
    // With a force limit the arm rises over the jam instead.
    let mut soft = SimPickCell::new(&rig, &cell, &spec, &g, poses);
    let stats = soft
        .stir(&path(Some(STIR_MAX_FORCE_N)))
        .expect("springs in the box");
    assert!(stats.peak_force_n <= STIR_MAX_FORCE_N + 1e-6, "{stats:?}");
    assert!(
        r + stats.max_lift_mm > 2.0 * r,
        "it rose over their tops: {stats:?}"
    );
    assert!(gap(&soft) > -0.05, "pressed together: {}", gap(&soft));
    assert!(in_box(&soft), "in the box: {:?}", soft.centers_in_cell());
    assert!(
        on_floor(&soft),
        "on the floor: {:?}",
        soft.centers_in_cell()
    );
}

#[test]
fn a_nudge_rolls_a_spring_off_the_wall_it_lies_along_and_makes_it_graspable() {
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let r = 0.5 * spec.outer_diameter_mm;
    let hy = 0.5 * cell.part_box.inner_size_mm[1];
    // Lying along x against the +y wall: no finger fits between it and the wall.
    let (mut box_, planner) = one_lying(0.0, hy - r - 0.3);
    match planner.plan(0) {
        Err(NoGrasp::Blocked { kind, .. }) => assert_eq!(kind, Some(ObstacleKind::Wall)),
        other => panic!("blocked by the wall expected: {other:?}"),
    }
    let target = planner.targets()[0].clone();
    let away = nudge_direction(&cell.part_box, planner.targets(), 0, ObstacleKind::Wall)
        .expect("off the wall");
    assert_eq!(away, [0.0, -1.0, 0.0]);
    let mut plan = plan_nudge(
        &cell.part_box,
        &spec,
        &g,
        &target.center,
        2.0 * r,
        2.0 * r,
        &away,
        3.0,
    )
    .expect("the fingers reach its top");
    // The closed fingers come down on the spring's top and press on it.
    plan.entry_tip_mm = box_.stir_entry_mm(&plan);
    assert!(
        (plan.entry_tip_mm - 2.0 * r).abs() < 1.0,
        "stopped on the top: {plan:?}"
    );
    plan.press_below_entry(crate::pick::push::NUDGE_PRESS_MM);
    let stats = box_
        .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
        .expect("a spring in the box");
    assert!(!stats.stalled, "{stats:?}");
    let c = box_.centers_in_cell()[0];
    assert!(c.y < hy - r - 5.0, "drawn off the wall: {c}");
    assert!((c.z - r).abs() < 1.0, "still lying on the floor: {c}");
    // Where it lies now, the planner finds a grasp.
    let moved = Target {
        center: c,
        grasp: c,
        ..target
    };
    let again = Planner::new(&cell.part_box, &spec, &g, vec![moved]);
    assert!(again.plan(0).is_ok(), "{:?}", again.plan(0));
}

/// An upright spring standing in a corner, touching both walls, leaves no room for a
/// finger on any side; the palm keeps off the walls only above their tops, so the
/// closed fingers can still reach its top ring, press on it and draw it out along one
/// wall, toppling it.
#[test]
fn a_nudge_draws_an_upright_spring_out_of_a_corner() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let r = 0.5 * spec.outer_diameter_mm;
    let half = 0.5 * spec.free_length_mm;
    let (hx, hy) = (
        0.5 * cell.part_box.inner_size_mm[0],
        0.5 * cell.part_box.inner_size_mm[1],
    );
    let frame = CellFrame::new(&rig, &cell.part_box);
    let center = Point3::new(hx - r - 0.3, -(hy - r - 0.3), half);
    let pose = physics::to_camera_pose(&frame, &center, &UnitQuaternion::identity());
    let mut box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
    let target = Target {
        detection: 0,
        center,
        axis: Vector3::z(),
        grasp: center + Vector3::z() * (half - 8.0),
        mode: GraspMode::EndFace,
        theta_deg: 90.0,
    };
    let planner = Planner::new(&cell.part_box, &spec, &g, vec![target.clone()]);
    match planner.plan(0) {
        Err(NoGrasp::Blocked { kind, .. }) => assert_eq!(kind, Some(ObstacleKind::Wall)),
        other => panic!("blocked by a wall expected: {other:?}"),
    }
    let away = nudge_direction(&cell.part_box, planner.targets(), 0, ObstacleKind::Wall).unwrap();
    // With the palm's reach below the walls' tops, no press point fits.
    assert!(
        plan_nudge(
            &cell.part_box,
            &spec,
            &g,
            &center,
            2.0 * half,
            2.0 * r,
            &away,
            3.0
        )
        .is_none()
    );
    let entry = |p: &StirPlan| box_.entry_tip_mm(p);
    let plan =
        plan_nudge_of(&cell.part_box, &spec, &g, &target, &away, &entry).expect("a nudge fits");
    assert!(
        (plan.entry_tip_mm - 2.0 * half).abs() < 1.0,
        "stopped on the top face: {plan:?}"
    );
    // It presses on the ring on the side it is drawn toward, the palm over the wall.
    assert!((plan.start_mm[0] - (center.x - spec.coil_radius_mm())).abs() < 1e-9);
    let stats = box_
        .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
        .expect("a spring in the box");
    assert!(!stats.stalled, "{stats:?}");
    let c = box_.centers_in_cell()[0];
    assert!(
        hx - c.x > 20.0,
        "drawn out of the corner along the wall: {c} ({stats:?})"
    );
    // Toppled, it lies on the floor, where nudges and grasps of lying springs take over.
    assert!((c.z - r).abs() < 1.0, "lying on the floor: {c}");
}

/// A lying spring at `c` (cell frame) along `axis`, as a detection that knows it exactly.
fn lying_target(c: Point3<f64>, axis: Vector3<f64>, detection: usize) -> Target {
    Target {
        detection,
        center: c,
        axis,
        grasp: c,
        mode: GraspMode::Center,
        theta_deg: 0.0,
    }
}

/// A cell with two springs lying at `centers` (cell frame) along `axis`, and their exact
/// detections.
fn lying_pair(centers: &[Point3<f64>; 2], axis: Vector3<f64>) -> (SimPickCell, Vec<Target>) {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis).expect("a turn");
    let poses = centers
        .iter()
        .map(|c| physics::to_camera_pose(&frame, c, &q))
        .collect();
    let g = GripperConfig::default();
    let box_ = SimPickCell::new(&rig, &cell, &SpringSpec::paper(), &g, poses);
    let targets = (0..2).map(|i| lying_target(centers[i], axis, i)).collect();
    (box_, targets)
}

#[test]
fn a_touching_pair_is_nudged_apart_sideways() {
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let r = 0.5 * spec.outer_diameter_mm;
    let hy = 0.5 * cell.part_box.inner_size_mm[1];
    // Side by side along y, 0.5 mm of air between the coils, their -y ends 14 mm from
    // the wall (the end of run 1 of the trial's pile 6): no finger fits between them.
    let axis = Vector3::y();
    let y = -hy + 14.0 + 0.5 * spec.free_length_mm;
    let centers = [
        Point3::new(29.0, y, r),
        Point3::new(29.0 + 2.0 * r + 0.5, y, r),
    ];
    let (mut box_, targets) = lying_pair(&centers, axis);
    let target = |c: Point3<f64>, detection| lying_target(c, axis, detection);
    let planner = Planner::new(&cell.part_box, &spec, &g, targets.clone());
    assert!(planner.plan(0).is_err() && planner.plan(1).is_err());
    let away = nudge_direction(&cell.part_box, &targets, 0, ObstacleKind::Spring(1)).expect("away");
    assert_eq!(away, [-1.0, 0.0, 0.0]);
    let mut plan = plan_nudge(
        &cell.part_box,
        &spec,
        &g,
        &centers[0],
        2.0 * r,
        2.0 * r,
        &away,
        3.0,
    )
    .expect("the fingers reach its top");
    plan.entry_tip_mm = box_.stir_entry_mm(&plan);
    plan.press_below_entry(crate::pick::push::NUDGE_PRESS_MM);
    let stats = box_
        .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
        .expect("springs in the box");
    assert!(!stats.stalled, "{stats:?}");
    let now = box_.centers_in_cell();
    assert!(now[0].x < centers[0].x - 6.0, "drawn off: {}", now[0]);
    assert!(
        (now[1] - centers[1]).norm() < 3.0,
        "the other stays: {}",
        now[1]
    );
    let after = Planner::new(
        &cell.part_box,
        &spec,
        &g,
        vec![target(now[0], 0), target(now[1], 1)],
    );
    let plan = after.plan(0).expect("a grasp between them now");
    let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
    assert_eq!(j.result, Ok(0), "{:?}", j.hit);
}

#[test]
fn a_slide_pushes_one_of_two_touching_springs_out_from_beside_the_other() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let spec = SpringSpec::paper();
    let g = GripperConfig::default();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let r = 0.5 * spec.outer_diameter_mm;
    // Side by side along a diagonal (30 deg from x), 0.5 mm of air between the coils:
    // no finger fits between them, and neither can be grasped.
    let yaw = 30f64.to_radians();
    let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let across = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let centers = [
        Point3::new(0.0, -10.0, r),
        Point3::new(0.0, -10.0, r) + across * (2.0 * r + 0.5),
    ];
    let (mut box_, targets) = lying_pair(&centers, axis);
    let target = |c: Point3<f64>, detection| lying_target(c, axis, detection);
    let planner = Planner::new(&cell.part_box, &spec, &g, targets.clone());
    for i in 0..2 {
        match planner.plan(i) {
            Err(NoGrasp::Blocked { kind, .. }) => {
                assert_eq!(kind, Some(ObstacleKind::Spring(1 - i)));
            }
            other => panic!("blocked by the other expected: {other:?}"),
        }
    }
    // Level pair: toward the farther wall along the axis.
    let sense = slide_sense(&cell.part_box, &spec, &targets, 0, 1).expect("a pair to slide");
    let mut plan = plan_slide(
        &cell.part_box,
        &spec,
        &g,
        &centers[0],
        &axis,
        sense,
        3.0,
        3.0,
    )
    .expect("room beyond the end");
    plan.entry_tip_mm = box_.stir_entry_mm(&plan);
    assert!(
        plan.entry_tip_mm <= plan.tip_height_mm + 0.1,
        "nothing where the fingers come down: {plan:?}"
    );
    let stats = box_
        .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
        .expect("springs in the box");
    assert!(!stats.stalled, "{stats:?}");
    let now = box_.centers_in_cell();
    let moved = now[0] - centers[0];
    let along = moved.dot(&axis) * sense;
    assert!(along > 12.0, "slid {along:.1} mm along its axis: {moved}");
    assert!(moved.dot(&across).abs() < 3.0, "kept beside: {moved}");
    assert!(
        (now[1] - centers[1]).norm() < 3.0,
        "the other stays: {}",
        now[1]
    );
    // Staggered now, the slid one can be grasped at its free end.
    let (_, turn) = cell_pose(&frame, &box_.poses()[0]);
    let axis_now = turn * Vector3::z();
    let after = Planner::new(
        &cell.part_box,
        &spec,
        &g,
        vec![
            Target {
                axis: axis_now,
                ..target(now[0], 0)
            },
            target(now[1], 1),
        ],
    );
    let plan = after.plan(0).expect("a grasp beside the free end");
    let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
    assert_eq!(j.result, Ok(0), "{:?}", j.hit);
    // Steep springs are not slid, nor springs that only cross.
    let mut steep = targets.clone();
    steep[0].theta_deg = 40.0;
    assert_eq!(slide_sense(&cell.part_box, &spec, &steep, 0, 1), None);
    let mut crossing = targets;
    crossing[1].axis = across;
    assert_eq!(slide_sense(&cell.part_box, &spec, &crossing, 0, 1), None);
}

#[test]
fn robot_poses_round_trip_to_the_tool_frame() {
    let (box_, planner) = one_lying(10.0, -20.0);
    let plan = planner.plan(0).unwrap();
    let pose = box_.robot_pose(&plan.frame, &plan.frame.grasp);
    let back = box_.tool_frame(&pose);
    assert!((back.grasp - plan.frame.grasp).norm() < 1e-9);
    assert!((back.approach - plan.frame.approach).norm() < 1e-9);
    assert!((back.closing - plan.frame.closing).norm() < 1e-9);
    assert!(pose.c_deg.abs() <= 90.0 + 1e-9, "{pose}");
}
