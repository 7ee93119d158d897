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
    let (l, r) = sketch::draw_pair(rig, &params.spring, springs, &style).unwrap();
    Pipeline::new(rig, params.clone())
        .unwrap()
        .run_full(&l, &r)
        .unwrap()
}

#[test]
fn isolated_springs_are_localised() {
    let rig = StereoRig::paper_env_a();
    // Drawn highlights sit exactly where the pose model puts them: no parallax error to correct.
    let mut params = Params::paper();
    params.pose.apply_parallax_correction = false;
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
