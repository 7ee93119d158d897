//! The committed calibration and preset files are the built-in defaults, and load cleanly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::calib::{self, StereoRig};
use coilpick::params::Params;
use std::path::Path;

#[test]
fn committed_paper_calibration_is_the_builtin_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/paper-env-a.json");
    let rig = calib::load_rig(&path).unwrap();
    assert_eq!(rig, StereoRig::paper_env_a());
    assert!(rig.is_ideal());
}

#[test]
fn committed_paper_preset_is_the_builtin_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring.json");
    assert_eq!(Params::load(&path).unwrap(), Params::paper());
}

#[test]
fn committed_paper_cell_is_the_builtin_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper-cell.json");
    assert_eq!(
        coilpick::sim::Cell::load(&path).unwrap(),
        coilpick::sim::Cell::paper()
    );
}

#[test]
fn the_fitted_simulation_preset_loads_and_corrects() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring-sim.json");
    let params = Params::load(&path).unwrap();
    assert_eq!(params.vision.spring, Params::paper().vision.spring);
    assert!(params.vision.pose.apply_parallax_correction);
    assert!(
        params.vision.pose.parallax_e_px > 0.5,
        "the convex-mirror term should be fitted"
    );
    // The optics model is there to try; the trial does better with the fitted terms.
    assert!(!params.vision.pose.specular_parallax);
    assert_eq!(params.vision.pose.light_mm, Some([25.5, -70.0, 0.0]));
}

#[test]
fn the_weighted_centroid_preset_differs_from_the_simulation_preset_only_where_it_must() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let sim = Params::load(&dir.join("paper-spring-sim.json")).unwrap();
    let mut weighted = Params::load(&dir.join("paper-spring-sim-weighted.json")).unwrap();
    assert!(
        weighted.vision.highlights.weighted_centroid && !sim.vision.highlights.weighted_centroid
    );
    // The optics model works the parallax error out; a..h, fitted on top of it, are small
    // (docs/accuracy.md), where the simulation preset's constant corrects pixels.
    assert!(weighted.vision.pose.specular_parallax && !sim.vision.pose.specular_parallax);
    assert!(
        weighted.vision.pose.parallax_c_px.abs() < 1.0 && sim.vision.pose.parallax_c_px.abs() > 2.0
    );
    // And the pose is fitted to the model's mirror points.
    assert!(weighted.vision.pose.fit_mirror_points && !sim.vision.pose.fit_mirror_points);
    assert!(weighted.vision.pose.refine_end_turns && !sim.vision.pose.refine_end_turns);
    assert_eq!(weighted.name, "paper-spring-sim-weighted");
    weighted.name.clone_from(&sim.name);
    weighted.description.clone_from(&sim.description);
    weighted.vision.highlights.weighted_centroid = false;
    let p = &mut weighted.vision.pose;
    p.specular_parallax = false;
    p.fit_mirror_points = false;
    p.refine_end_turns = false;
    p.parallax_a_px_per_deg = sim.vision.pose.parallax_a_px_per_deg;
    p.parallax_b = sim.vision.pose.parallax_b;
    p.parallax_c_px = sim.vision.pose.parallax_c_px;
    p.parallax_e_px = sim.vision.pose.parallax_e_px;
    p.parallax_g_px = sim.vision.pose.parallax_g_px;
    p.parallax_h_px = sim.vision.pose.parallax_h_px;
    assert_eq!(weighted, sim, "the two presets drifted apart");
}
