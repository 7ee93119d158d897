//! The images: the layer toggles above them, the selection and its explanation, the tooltip of
//! the highlight under the pointer and what a click selects.

use super::WorkbenchApp;
use super::right_panel::RightTab;
use crate::gui::detail::sections_for;
use crate::gui::view::{Selection, ViewContent, stereo_view_ui};
use crate::vision::PipelineOutput;
use crate::vision::explain::{Section, Side, group_of_highlight};

impl WorkbenchApp {
    /// The layer toggles and the zoom buttons above the images.
    pub(super) fn layers_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            let l = &mut self.layers;
            ui.toggle_value(&mut l.binary, "binary");
            ui.toggle_value(&mut l.highlights, "highlights");
            ui.toggle_value(&mut l.groups, "groups");
            ui.toggle_value(&mut l.axes, "axes");
            ui.toggle_value(&mut l.ellipses, "ellipses");
            ui.toggle_value(&mut l.correspondences, "correspondences");
            ui.toggle_value(&mut l.labels, "pose labels");
            ui.toggle_value(&mut l.grasps, "grasps");
            ui.separator();
            if ui.button("Fit").clicked() {
                self.view.fit_pending = true;
            }
            if ui.button("1:1").clicked() {
                self.view.zoom = 1.0;
            }
            ui.label(format!("{:.0} %", self.view.zoom * 100.0));
        });
    }

    /// The selection and its explanation.
    #[must_use]
    pub fn selection(&self) -> (Option<Selection>, &[Section]) {
        (self.selection, &self.sections)
    }

    /// Selects something in the images.
    pub fn select(&mut self, selection: Option<Selection>) {
        self.selection = selection;
        self.refresh_sections();
    }

    /// Explains the selection again (after a new result or a new selection).
    pub(super) fn refresh_sections(&mut self) {
        self.sections = match (&self.result, self.selection, &self.result_params) {
            (Some(r), Some(s), Some(p)) => sections_for(r, p, s),
            _ => Vec::new(),
        };
    }

    /// The tooltip of the highlight under the pointer, and what a click selects (its
    /// details shown on the right).
    pub(super) fn hover_and_click(&mut self, ui: &egui::Ui, resp: crate::gui::view::ViewResponse) {
        let Some(r) = self.result.clone() else {
            return;
        };
        let side_of = |s: Side| if s == Side::Left { &r.left } else { &r.right };
        if let Some(h) = resp.hover {
            let at = side_of(h.side)
                .highlights
                .at(h.image_px[0] as i32, h.image_px[1] as i32);
            if let Some(id) = at
                && let Some(hl) = side_of(h.side).highlights.items.get(id)
            {
                egui::Tooltip::always_open(
                    ui.ctx().clone(),
                    ui.layer_id(),
                    egui::Id::unique("highlight-tip"),
                    egui::PopupAnchor::Pointer,
                )
                .show(|ui| {
                    ui.label(format!(
                        "{} highlight {id} ({:?})\nh_area {:.0} px\nh_laxis {:.1}°\nh_cm {:.3}",
                        h.side.name(),
                        hl.class,
                        hl.area_px,
                        hl.long_axis_rad.to_degrees(),
                        hl.curvature
                    ));
                });
            }
        }
        if let Some(c) = resp.clicked {
            let hit = side_of(c.side)
                .highlights
                .at(c.image_px[0] as i32, c.image_px[1] as i32);
            let selection = self.pick_at(&r, c.side, c.image_px, hit);
            self.select(selection);
            self.right_tab = RightTab::Details;
        }
    }

    /// What a click at `p` selects: the spring the highlight belongs to, else its group, else
    /// the highlight; without a highlight, the nearest spring within 20 px.
    pub(super) fn pick_at(
        &self,
        r: &PipelineOutput,
        side: Side,
        p: [f64; 2],
        hit: Option<usize>,
    ) -> Option<Selection> {
        let springs = &r.detections.springs;
        let image_ref = |s: &crate::vision::Spring| {
            if side == Side::Left {
                s.left.clone()
            } else {
                s.right.clone()
            }
        };
        if let Some(h) = hit {
            if let Some(k) = springs
                .iter()
                .position(|s| image_ref(s).highlights.contains(&h))
            {
                return Some(Selection::Spring(k));
            }
            if let Some(g) = group_of_highlight(r, side, h) {
                if let Some(k) = springs.iter().position(|s| {
                    s.kind == crate::vision::SpringKind::Side && image_ref(s).source_id == g
                }) {
                    return Some(Selection::Spring(k));
                }
                return Some(Selection::Group(side, g));
            }
            return Some(Selection::Highlight(side, h));
        }
        springs
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let c = image_ref(s).centroid_px;
                (k, (c[0] - p[0]).hypot(c[1] - p[1]))
            })
            .filter(|(_, d)| *d < 20.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| Selection::Spring(k))
    }

    /// The central panel: the layer toggles and both images with the layers drawn; then what
    /// the pointer hovers or clicks.
    pub(super) fn central_ui(&mut self, ui: &mut egui::Ui) {
        self.layers_ui(ui);
        self.upload_pending_binary();
        let content = ViewContent {
            layers: &self.layers,
            image_size_px: self
                .frame
                .as_ref()
                .map(|f| [f.left.width(), f.left.height()]),
            result: self.result.as_deref(),
            textures: self.textures.as_ref(),
            grasp_px: &self.grasp_px,
            path_px: &self.path_px,
            selection: self.selection,
        };
        let resp = stereo_view_ui(ui, &mut self.view, &content);
        self.hover_and_click(ui, resp);
    }
}
