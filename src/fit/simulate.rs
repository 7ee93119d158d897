//! Samples for the fit from the simulated cell (`coilpick fit --sim`): isolated springs
//! rendered at random heights, angles and positions, detected without the correction, each
//! with the true height of its axis over the detected centre, from the simulator's truth or
//! from a simulated robot touch-off.

use super::MeasuredSample;
use crate::calib::{CalibError, StereoRig};
use crate::eval::{MATCH_RADIUS_MM, axis_height_over_mm};
use crate::params::Params;
use crate::pick::targets::targets_in_cell;
use crate::sim::Cell;
use crate::sim::pick_cell::{SimPickCell, TouchOffMiss};
use crate::sim::render::{Cuboid, SpringPose};
use crate::sim::scene;
use crate::vision::{Detections, Pipeline, SpringKind, VisionError};
use crate::workcell::CellFrame;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::ops::Range;

/// Every other simulated spring lies nearly flat: theta drawn from this range, degrees.
pub const NEARLY_LYING_THETA_DEG: Range<f64> = 0.0..8.0;
/// The others are inclined: theta drawn from this range, degrees (steeper ones scatter by
/// millimetres, not along a curve the terms can follow).
pub const INCLINED_THETA_DEG: Range<f64> = 10.0..60.0;
/// Directions of the simulated springs, degrees.
const PHI_DEG: Range<f64> = -90.0..90.0;
/// Heights the simulated springs are raised by over the floor, mm.
const LIFT_MM: Range<f64> = 0.0..40.0;
/// The simulated springs lie at least this far from the walls beyond half their length, mm.
const WALL_MARGIN_MM: f64 = 12.0;

/// Where a simulated sample's true height comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heights {
    /// The simulator's truth.
    Truth,
    /// A simulated robot touch-off: the arm's closed gripper, its fingertips' face tilted
    /// parallel to the detected axis, moves in, guarded, onto the detected centre and stops on
    /// the turns' tops; the axis lies a coil radius behind the face.
    TouchOff,
}

/// Errors of a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The pipeline failed.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// A scene could not be rendered (the rig does not rectify).
    #[error(transparent)]
    Render(#[from] CalibError),
}

/// The samples of a simulation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimulatedSamples {
    /// The samples, with the true heights asked for.
    pub samples: Vec<MeasuredSample>,
    /// With touch-off heights: the same springs with the simulator's truth.
    pub truth: Vec<MeasuredSample>,
    /// With touch-off heights: how the touch-offs went.
    pub touch_offs: TouchOffs,
}

/// How the touch-offs of a simulation went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TouchOffs {
    /// Touched height minus the true axis height, mm, one per touch-off that stopped on its
    /// spring.
    pub errors_mm: Vec<f64>,
    /// The touch-offs left out, counted by why.
    pub missed: BTreeMap<String, usize>,
}

impl TouchOffs {
    /// One line: how many touch-offs, which were left out and their mean error.
    #[must_use]
    pub fn summary(&self) -> String {
        let n = self.errors_mm.len().max(1) as f64;
        let mean = self.errors_mm.iter().sum::<f64>() / n;
        let mean_abs = self.errors_mm.iter().map(|e| e.abs()).sum::<f64>() / n;
        let missed: Vec<String> = self
            .missed
            .iter()
            .map(|(why, n)| format!("{n} where {why}"))
            .collect();
        format!(
            "{} touch-offs ({}): touched height minus truth {mean:+.2} mm mean, \
             {mean_abs:.2} mm mean absolute",
            self.errors_mm.len(),
            if missed.is_empty() {
                "every one stopped on its spring".to_owned()
            } else {
                format!("left out: {}", missed.join(", "))
            }
        )
    }
}

/// A simulated spring found by the pipeline.
struct Found {
    /// Everything detected in its scene.
    detections: Detections,
    /// The detection that is the spring.
    index: usize,
    /// Its sample, with the simulator's true height.
    sample: MeasuredSample,
}

/// The simulated cell as the fit samples it: the rig, the cell, the preset's spring and
/// gripper, and the preset's pipeline without the parallax correction.
pub struct Simulation<'a> {
    rig: &'a StereoRig,
    cell: &'a Cell,
    params: &'a Params,
    pipeline: Pipeline,
    frame: CellFrame,
}

impl<'a> Simulation<'a> {
    /// The simulation of `cell` seen by `rig`, detecting with `params` without the parallax
    /// correction.
    ///
    /// # Errors
    /// [`VisionError`] when the pipeline cannot be built.
    pub fn new(
        rig: &'a StereoRig,
        params: &'a Params,
        cell: &'a Cell,
    ) -> Result<Self, VisionError> {
        let mut vision = params.vision.clone();
        vision.pose.apply_parallax_correction = false;
        Ok(Self {
            rig,
            cell,
            params,
            pipeline: Pipeline::new(rig, vision)?,
            frame: CellFrame::new(rig, &cell.part_box),
        })
    }

    /// `f T` of the rectified rig, px mm (what samples files without the column take).
    #[must_use]
    pub fn focal_baseline_px_mm(&self) -> f64 {
        let rect = self.pipeline.rig();
        rect.focal_px * rect.baseline_mm
    }

    /// Samples of `count` isolated springs, spring k with seed `seed + k`; their true
    /// heights as `heights` says.
    /// Springs the pipeline does not find, and touch-offs that do not stop on their spring,
    /// give no sample.
    ///
    /// # Errors
    /// [`SimulateError`] when a scene cannot be rendered or detected.
    pub fn samples(
        &self,
        count: usize,
        seed: u64,
        heights: Heights,
    ) -> Result<SimulatedSamples, SimulateError> {
        let spec = &self.params.vision.spring;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut out = SimulatedSamples::default();
        for k in 0..count {
            let theta: f64 = if k % 2 == 0 {
                rng.random_range(NEARLY_LYING_THETA_DEG)
            } else {
                rng.random_range(INCLINED_THETA_DEG)
            };
            let phi: f64 = rng.random_range(PHI_DEG);
            let lift: f64 = rng.random_range(LIFT_MM);
            let at = scene::random_position(self.cell, spec, &mut rng, WALL_MARGIN_MM);
            let seed = seed.wrapping_add(k as u64);
            let spin = scene::random_spin(seed);
            let (pose, blocks) =
                scene::single_raised(self.rig, self.cell, spec, at, theta, phi, spin, lift);
            let Some(found) = self.find(pose, &blocks, seed)? else {
                continue;
            };
            if heights == Heights::Truth {
                out.samples.push(found.sample);
                continue;
            }
            match self.touch_off(&found.detections, found.index, pose) {
                None => {}
                Some(Err(miss)) => {
                    *out.touch_offs.missed.entry(miss.to_string()).or_insert(0) += 1;
                }
                Some(Ok(h)) => {
                    let truth = found.sample;
                    out.touch_offs.errors_mm.push(h - truth.true_height_mm);
                    out.samples.push(MeasuredSample {
                        true_height_mm: h,
                        ..truth
                    });
                    out.truth.push(truth);
                }
            }
        }
        Ok(out)
    }

    /// Renders the spring at `pose` alone (with `blocks` under it), detects it and finds it:
    /// the side detection nearest its true centre, within the match radius. Its true height
    /// is the true axis' height over the detected centre, as a touch-off there would measure
    /// it: the correction moves the highlights' depth, and where along its axis the centre
    /// landed is another error (the silhouette ends').
    fn find(
        &self,
        pose: SpringPose,
        blocks: &[Cuboid],
        seed: u64,
    ) -> Result<Option<Found>, SimulateError> {
        let spec = &self.params.vision.spring;
        let r = scene::render_scene(self.rig, self.cell, spec, &[pose], blocks, "single", seed)?;
        let Some(truth) = r.truth.springs.first() else {
            return Ok(None);
        };
        let detections = self.pipeline.run(&r.left, &r.right)?;
        let rect = self.pipeline.rig();
        let nearest = detections
            .springs
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == SpringKind::Side)
            .map(|(i, s)| {
                let e =
                    nalgebra::Vector3::from(s.center_mm) - nalgebra::Vector3::from(truth.center_mm);
                (e.norm(), i, s)
            })
            .filter(|(d, _, _)| *d <= MATCH_RADIUS_MM)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((_, index, s)) = nearest else {
            return Ok(None);
        };
        let sample = MeasuredSample {
            disparity_px: s.disparity_px,
            phi_deg: s.phi_deg,
            height_mm: s.height_mm,
            true_height_mm: axis_height_over_mm(truth, s.center_mm, rect.reference_plane.normal),
            theta_deg: s.theta_deg,
            focal_baseline_px_mm: rect.focal_px * rect.baseline_mm,
        };
        Ok(Some(Found {
            detections,
            index,
            sample,
        }))
    }

    /// A touch-off on detection `index` of `detections`, the spring at `pose` alone in the
    /// cell: the closed gripper moves in, guarded, onto the detected centre; the height of the
    /// axis it found, or why it did not stop on the spring (`None`: no target for the
    /// detection).
    fn touch_off(
        &self,
        detections: &Detections,
        index: usize,
        pose: SpringPose,
    ) -> Option<Result<f64, TouchOffMiss>> {
        let targets = targets_in_cell(detections, self.pipeline.rig(), &self.frame);
        let spec = &self.params.vision.spring;
        let arm = SimPickCell::new(self.rig, self.cell, spec, &self.params.gripper, vec![pose]);
        let target = targets.get(index)?;
        Some(arm.touch_off_axis_height_mm(target))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_samples_hold_true_heights_and_touch_offs_come_near_them() {
        let (rig, params, cell) = (StereoRig::paper_env_a(), Params::paper(), Cell::paper());
        let sim = Simulation::new(&rig, &params, &cell).unwrap();
        assert!(sim.focal_baseline_px_mm() > 0.0);
        let truth = sim.samples(2, 100, Heights::Truth).unwrap();
        assert!(!truth.samples.is_empty() && truth.truth.is_empty());
        for s in &truth.samples {
            assert!((s.height_mm - s.true_height_mm).abs() < 10.0, "{s:?}");
        }
        let touched = sim.samples(2, 100, Heights::TouchOff).unwrap();
        let n = touched.samples.len();
        assert_eq!(touched.truth.len(), n);
        assert_eq!(touched.touch_offs.errors_mm.len(), n);
        let missed: usize = touched.touch_offs.missed.values().sum();
        assert_eq!(n + missed, truth.samples.len());
        for (t, s) in touched.truth.iter().zip(&touched.samples) {
            assert!(
                (t.true_height_mm - s.true_height_mm).abs() < 3.0,
                "{t:?} {s:?}"
            );
        }
        assert!(touched.touch_offs.summary().contains(" touch-offs ("));
    }
}
