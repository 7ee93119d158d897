//! The settings of picking runs: the piles of a trial and the picking policy every cycle
//! follows (obstacle models, retries, pushes, the arm's speed).

use super::planner::ObstacleModel;

/// The default force limit of a stir, N: some four hundred times what it takes to slide one
/// spring over steel (12 g, friction 0.4: 0.05 N), so entangled rows of springs move. In the
/// simulated cell it leaves the wires apart (seed 1, eight sweeps: gaps of -0.01 to -0.03 mm,
/// as poured); 40 N pressed two wires 0.98 mm into each other.
pub const STIR_MAX_FORCE_N: f64 = 20.0;

/// How many stirs in a row a run makes before it ends when nothing detected can be
/// grasped. Three ended runs with 8-22 springs left in a dense, low pile where each sweep
/// changed the pile but freed nothing yet (`docs/accuracy.md`, 2026-12-15); six did not.
pub const DEFAULT_MAX_STIRS: usize = 6;

/// Settings of a trial: the piles, and the picking policy every cycle follows.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOptions {
    /// Springs poured into the box per run.
    pub springs: usize,
    /// Runs (each a fresh pile).
    pub runs: usize,
    /// Seed of the first run; run k uses `seed + k`.
    pub seed: u64,
    /// Plan collision-free approaches (false: the paper's straight-down grasp, unchecked).
    pub collision_check: bool,
    /// Also keep the fingers away from every highlight seen in both images (springs that
    /// were not recognised), not only from the recognised springs.
    pub highlight_points: bool,
    /// Also keep the fingers away from the pile's visible surface measured by dense stereo
    /// ([`crate::vision::dense`]), off the recognised springs: springs whose highlights
    /// were not seen in both images show there. Only with `collision_check` and
    /// `highlight_points`.
    pub dense_surface: bool,
    /// When nothing is feasible with the most cautious obstacle model, try the less cautious
    /// one (half-size bodies under the unrecognised highlights) before stirring or giving up.
    pub fallback: bool,
    /// Only when stirring has brought nothing within reach (`max_stirs` stirs in a row), try
    /// the less cautious models as `fallback` does, and after them the highlights alone and
    /// the recognised springs alone ([`TrialOptions::tiers`]), before the run ends.
    pub last_resort: bool,
    /// A run stops after this many failed picks in a row.
    pub max_consecutive_failures: usize,
    /// A detection within this distance of a grasp that failed earlier in the run is tried
    /// only after all others, mm.
    pub retry_radius_mm: f64,
    /// A place (a detection within `retry_radius_mm` of grasps that failed earlier in the run)
    /// is tried at most this many times in a run: grasping again what came up empty or hit a
    /// neighbour, with the same images, fails the same way.
    pub max_tries_per_place: usize,
    /// When nothing detected can be grasped (or `max_consecutive_failures` picks in a row
    /// failed), stir the pile with the closed gripper ([`super::stir`]) up to this many times
    /// in a row before the run ends; a pick that holds resets the count. 0: never stir, as
    /// the paper. Only with `collision_check`.
    pub max_stirs: usize,
    /// Detections with a confidence under this (the share of their highlights paired, times
    /// the template score), and those that could only float ([`resting`]), are tried only
    /// once stirring has brought nothing else within reach (`max_stirs` stirs in a row): most
    /// are false pairings.
    pub min_confidence: f64,
    /// Before stirring, nudge a detected spring whose grasp a wall or a neighbour blocks
    /// away from it ([`plan_nudge`]), or, lying alongside a neighbour it touches, slide it
    /// lengthwise out from beside it ([`plan_slide`]). Only with `collision_check`.
    pub nudge: bool,
    /// Speed of the gripper through the pile while stirring, mm/s.
    pub stir_speed_mm_s: f64,
    /// The largest force the arm pushes the pile with while stirring, N (`None`: as hard as
    /// it takes, a kinematic tool); a jam stops the sweep.
    pub stir_max_force_n: Option<f64>,
    /// Gripper open/close time, s.
    pub gripper_time_s: f64,
    /// Speed override of the arm, percent.
    pub override_percent: f64,
    /// Pick with the controller (or `coilpick robot-emu`) at this `host:port` over the R3
    /// protocol instead of the in-process simulated arm; the cell still judges the picks.
    pub robot_address: Option<String>,
}

impl TrialOptions {
    /// The defaults: five runs of 45 springs from seed 1, collision-free planning with every
    /// obstacle model, nudges and force-limited stirs. The CLI's and the workbench's
    /// defaults are these.
    pub const DEFAULT: Self = Self {
        springs: 45,
        runs: 5,
        seed: 1,
        collision_check: true,
        highlight_points: true,
        dense_surface: true,
        fallback: false,
        last_resort: true,
        max_consecutive_failures: 5,
        retry_radius_mm: 8.0,
        max_tries_per_place: 2,
        max_stirs: DEFAULT_MAX_STIRS,
        nudge: true,
        min_confidence: 0.5,
        stir_speed_mm_s: 100.0,
        stir_max_force_n: Some(STIR_MAX_FORCE_N),
        gripper_time_s: 0.3,
        override_percent: 50.0,
        robot_address: None,
    };
}

impl Default for TrialOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl TrialOptions {
    /// The obstacle models a cycle tries, most cautious first, after `stirs_in_a_row` stirs
    /// with no pick between ([`ObstacleModel::tiers`]). Once stirring has brought nothing
    /// within reach (`max_stirs` in a row) and with `last_resort`, the less cautious models
    /// are tried too before the run ends, down to the recognised springs alone: the guarded
    /// descent stops on what it meets (and the planner keeps away from it from then on), so
    /// a wrong guess costs an attempt, where giving up leaves the springs in the box.
    #[must_use]
    pub fn tiers(&self, stirs_in_a_row: usize) -> Vec<ObstacleModel> {
        let last_resort = self.last_resort && stirs_in_a_row >= self.max_stirs;
        let mut tiers = ObstacleModel::tiers(
            self.collision_check,
            self.highlight_points,
            self.fallback || last_resort,
        );
        if last_resort && self.collision_check && self.highlight_points {
            tiers.extend([ObstacleModel::SeenPoints, ObstacleModel::Recognised]);
        }
        tiers
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_less_cautious_model_is_tried_only_once_stirring_is_exhausted() {
        use ObstacleModel::{Recognised, SeenBodies, SeenHalfBodies, SeenPoints};
        let options = TrialOptions::default();
        let m = options.max_stirs;
        assert_eq!(options.tiers(0), vec![SeenBodies]);
        assert_eq!(options.tiers(m - 1), vec![SeenBodies]);
        assert_eq!(
            options.tiers(m),
            vec![SeenBodies, SeenHalfBodies, SeenPoints, Recognised]
        );
        let never = TrialOptions {
            last_resort: false,
            ..TrialOptions::default()
        };
        assert_eq!(never.tiers(m), vec![SeenBodies]);
        let always = TrialOptions {
            fallback: true,
            last_resort: false,
            ..TrialOptions::default()
        };
        assert_eq!(always.tiers(0), vec![SeenBodies, SeenHalfBodies]);
        let paper = TrialOptions {
            collision_check: false,
            ..TrialOptions::default()
        };
        assert_eq!(paper.tiers(m), vec![ObstacleModel::Unchecked]);
    }
}
