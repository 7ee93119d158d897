//! Planning the pick of the selected spring for the robot window.

use super::app::WorkbenchApp;
use super::view::Selection;

impl WorkbenchApp {
    /// Plans the pick of the selected spring for the robot window: the path is drawn on the
    /// images and waits there for the operator's confirmation.
    pub fn plan_selected_pick(&mut self) {
        let (Some(Selection::Spring(k)), Some(result)) = (self.selection, self.result.clone())
        else {
            self.robot
                .messages
                .push((true, "select a spring in the images first".to_owned()));
            return;
        };
        let rect = match crate::calib::RectifiedRig::new(&self.rig) {
            Ok(r) => r,
            Err(e) => {
                self.robot.messages.push((true, format!("rig: {e}")));
                return;
            }
        };
        let frame = crate::workcell::CellFrame::new(&self.rig, &self.cell.part_box);
        let robot =
            crate::pick::geometry::RobotFromCell::of_rig(&self.rig, &rect, &self.cell.part_box);
        // The pile's surface, as the trial plans with it (about 0.1 s, once per request).
        let surface = match crate::pick::surface::DenseSurface::measure(
            &result,
            &rect,
            &frame,
            &self.cell.part_box,
            &self.params.vision.spring,
        ) {
            Ok(s) => Some(s),
            Err(e) => {
                self.robot
                    .messages
                    .push((true, format!("dense surface: {e}; planning without it")));
                None
            }
        };
        match crate::pick::planner::plan_detection(
            &result,
            &rect,
            &frame,
            &self.cell.part_box,
            &self.params.vision.spring,
            &self.params.gripper,
            self.params.vision.stereo.max_highlight_row_diff_px,
            surface.as_ref(),
            k,
            true,
        ) {
            Ok((plan, model)) => {
                let path = crate::pick::path::PickPath::of(&plan, &self.params.gripper, &robot);
                let left_from_cell = |p: &nalgebra::Point3<f64>| {
                    nalgebra::Point3::from(rect.rect_from_left * frame.to_camera(p).coords)
                };
                self.path_px = path
                    .points
                    .iter()
                    .map(|p| {
                        let q = left_from_cell(p);
                        let (l, r) = (rect.project_left(&q), rect.project_right(&q));
                        [[l.x, l.y], [r.x, r.y]]
                    })
                    .collect();
                let clearance = if plan.clearance_mm.is_finite() {
                    format!("{:.1} mm", plan.clearance_mm)
                } else {
                    "unchecked".to_owned()
                };
                let summary = format!(
                    "tilt {:.0}° · clearance {clearance} · obstacle model {model:?} · {} · robot frame: {}",
                    plan.frame.tilt_deg(),
                    plan.closest.map_or_else(
                        || "nothing near".to_owned(),
                        |c| format!("closest: {}", c.1)
                    ),
                    robot.source
                );
                self.robot.pending = Some(super::robot_panel::PendingPick {
                    spring: k,
                    path,
                    summary,
                });
            }
            Err(e) => {
                self.path_px.clear();
                self.robot
                    .messages
                    .push((true, format!("spring {}: {e}", k + 1)));
            }
        }
    }
}
