//! Grasp planning on the bundled pile with the dense surface: where the surface lies, what it
//! says of each detection, and the supervised "go to grasp" refusing a false one.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::pick::cycle::{Picker, Setup};
use coilpick::pick::geometry::ObstacleKind;
use coilpick::pick::options::TrialOptions;
use coilpick::pick::planner::{NoGrasp, Planner};
use coilpick::pick::surface::{DenseSurface, dense_obstacles};
use coilpick::pick::targets::{in_spring_cylinder, targets_in_cell};
use coilpick::vision::PipelineOutput;
use coilpick::workcell::{CellFrame, GripperConfig};
use nalgebra::{Point3, Vector3};

/// The committed sample pile (23 springs): its pair, truth, rig and cell.
fn sample_pile() -> (
    image::GrayImage,
    image::GrayImage,
    coilpick::sim::scene::Truth,
) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sample");
    let load = |name: &str| image::open(dir.join(name)).unwrap().to_luma8();
    let truth: coilpick::sim::scene::Truth =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    (load("left.png"), load("right.png"), truth)
}

/// The sample pile run through the pipeline with the simulated cell's preset: truth,
/// preset, pipeline, its output and the cell frame.
fn sample_run() -> (
    coilpick::sim::scene::Truth,
    coilpick::params::Params,
    coilpick::vision::Pipeline,
    PipelineOutput,
    CellFrame,
) {
    let (left, right, truth) = sample_pile();
    let params = coilpick::params::Params::simulated_cell().unwrap();
    let pipeline = coilpick::vision::Pipeline::new(&truth.rig, params.clone().vision).unwrap();
    let output = pipeline.run_full(&left, &right).unwrap();
    let frame = CellFrame::new(&truth.rig, &truth.cell.part_box);
    (truth, params, pipeline, output, frame)
}

#[test]
fn the_dense_surface_lies_on_the_springs_and_covers_the_visible_ones() {
    let (truth, params, pipeline, output, frame) = sample_run();
    let rect = pipeline.rig();
    let spec = &params.vision.spring;
    // All steel (no targets left out): each point on one of the true springs.
    let steel = dense_obstacles(&output, rect, &frame, &truth.cell.part_box, spec, &[]).unwrap();
    let springs: Vec<(Point3<f64>, Vector3<f64>)> = truth
        .springs
        .iter()
        .map(|s| {
            let c = frame.to_cell(&Point3::from(s.center_mm));
            let a = frame.to_cell(&Point3::from(
                nalgebra::Vector3::from(s.center_mm) + nalgebra::Vector3::from(s.axis),
            )) - c;
            (c, a.normalize())
        })
        .collect();
    let near = |p: &Point3<f64>, (c, a): &(Point3<f64>, Vector3<f64>), m: f64| {
        in_spring_cylinder(p, c, a, spec, m)
    };
    let on_steel = steel
        .iter()
        .filter(|p| springs.iter().any(|s| near(p, s, 2.0)))
        .count();
    let covered = truth
        .springs
        .iter()
        .zip(&springs)
        .filter(|(t, _)| t.visible_fraction >= 0.7)
        .map(|(_, s)| steel.iter().filter(|p| near(p, s, 1.0)).count() >= 10)
        .collect::<Vec<_>>();
    let share = on_steel as f64 / steel.len().max(1) as f64;
    let coverage = covered.iter().filter(|c| **c).count() as f64 / covered.len() as f64;
    assert!(steel.len() > 200, "{}", steel.len());
    assert!(share >= 0.9, "{share}");
    assert!(coverage >= 0.9, "{coverage}");
}

#[test]
fn the_dense_surface_bears_out_the_detections_and_is_seen_through_a_false_one() {
    let (truth, params, pipeline, output, frame) = sample_run();
    let rect = pipeline.rig();
    let spec = &params.vision.spring;
    let surface = DenseSurface::measure(&output, rect, &frame, &truth.cell.part_box, spec).unwrap();
    let mut targets = targets_in_cell(&output.detections, rect, &frame);
    assert!(targets.len() >= 10, "{}", targets.len());
    // A false pairing floating over the pile: above the highest detection's centre by
    // three spring diameters, where nothing is.
    let top = targets
        .iter()
        .max_by(|a, b| a.center.z.total_cmp(&b.center.z))
        .unwrap()
        .clone();
    let mut ghost = top.clone();
    ghost.detection = targets.len();
    ghost.center.z += 3.0 * spec.outer_diameter_mm;
    ghost.grasp.z += 3.0 * spec.outer_diameter_mm;
    targets.push(ghost);
    let evidence = surface.evidence(&targets, spec);
    let (real, false_one) = evidence.split_at(targets.len() - 1);
    for (t, e) in targets.iter().zip(real) {
        assert!(
            !e.contradicts(),
            "detection {} at {:?}: {e:?}",
            t.detection,
            t.center
        );
        assert!(e.on >= 100, "detection {}: {e:?}", t.detection);
    }
    let e = false_one[0];
    assert!(e.contradicts(), "{e:?}");
    // Its sight lines end on the detection it floats over.
    assert!(e.through >= 100, "{e:?}");
    // The planner no longer keeps the fingers off it once told, and still off the others.
    let g = GripperConfig::default();
    let ghost = targets.len() - 1;
    let planner = Planner::new(&truth.cell.part_box, spec, &g, targets.clone());
    let n = planner.obstacles().len();
    let planner = planner.with_surface(&[], &evidence);
    assert_eq!(planner.obstacles().len(), n - 1);
    assert!(
        !planner
            .obstacles()
            .iter()
            .any(|o| o.kind == ObstacleKind::Spring(ghost))
    );
}

#[test]
fn go_to_grasp_refuses_a_detection_the_surface_is_seen_through_and_plans_the_real_ones() {
    let (truth, params, pipeline, mut output, frame) = sample_run();
    // A false pairing: the first detection brought 7 % nearer the cameras along its line of
    // sight, some 50 mm over the pile.
    let mut ghost = output.detections.springs[0].clone();
    ghost.center_mm = ghost.center_mm.map(|v| 0.93 * v);
    ghost.grasp_mm = ghost.grasp_mm.map(|v| 0.93 * v);
    output.detections.springs.push(ghost);
    let ghost = output.detections.springs.len() - 1;
    let pair = (output.left.image.clone(), output.right.image.clone());
    let output = std::sync::Arc::new(output);
    // As the workbench plans a supervised pick: the cycle's picker, with and without the
    // dense surface.
    let with_surface = TrialOptions::DEFAULT;
    let without_surface = TrialOptions {
        dense_surface: false,
        ..TrialOptions::DEFAULT
    };
    let plans = |options: &TrialOptions| {
        let setup = Setup {
            pipeline: &pipeline,
            params: &params,
            part_box: &truth.cell.part_box,
            frame,
            options,
        };
        let picker = Picker::new(setup);
        let seen = picker
            .observation_of(
                std::sync::Arc::clone(&output),
                pair.clone(),
                0.0,
                std::time::Instant::now(),
            )
            .unwrap();
        (0..=ghost)
            .map(|i| picker.plan_detection(&seen, i))
            .collect::<Vec<_>>()
    };
    let surface = plans(&with_surface);
    match &surface[ghost] {
        Err(NoGrasp::SeenThrough { evidence }) => assert!(evidence.through >= 40),
        other => panic!("{other:?}"),
    }
    let plain = plans(&without_surface);
    assert!(!matches!(plain[ghost], Err(NoGrasp::SeenThrough { .. })));
    let planned = surface[..ghost].iter().filter(|p| p.is_ok()).count();
    assert!(planned >= 3, "{planned} of {ghost}");
    // No real detection is refused as seen through.
    for (i, p) in surface[..ghost].iter().enumerate() {
        assert!(
            !matches!(p, Err(NoGrasp::SeenThrough { .. })),
            "detection {i}"
        );
    }
}
