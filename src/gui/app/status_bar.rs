//! The status bar: where the frame came from, what the result holds, timings, errors and the
//! log.

use super::WorkbenchApp;
use crate::vision::PipelineOutput;
use egui::Color32;

/// The colour of errors in the status bar and the log.
const ERROR_COLOUR: Color32 = Color32::from_rgb(230, 90, 90);

impl WorkbenchApp {
    /// The status line (frame, result, timings, activity), the run error and the log.
    pub(super) fn status_ui(&self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            match &self.frame {
                Some(f) => ui.label(&f.label),
                None => ui.label("no images"),
            };
            ui.separator();
            if let Some(r) = &self.result {
                self.result_status_ui(ui, r);
            }
            if self.busy() {
                ui.spinner();
            }
            self.frame_time_ui(ui);
        });
        if let Some(e) = &self.run_error {
            ui.colored_label(ERROR_COLOUR, e);
        }
        // The newest line of the log, when it is an error, stays in sight: a pair that could
        // not be opened must not hide behind the collapsed log.
        if let Some(last) = self.log.last().filter(|l| l.error) {
            ui.colored_label(ERROR_COLOUR, &last.text);
        }
        self.log_ui(ui);
    }

    /// What the result holds and how long its stages took (hidden for snapshot tests).
    fn result_status_ui(&self, ui: &mut egui::Ui, r: &PipelineOutput) {
        let t = &r.detections.timings_ms;
        let c = &r.detections.counts;
        ui.label(format!(
            "{} springs · highlights {}/{} · groups {}/{} · matches {}+{}",
            r.detections.springs.len(),
            c.side_highlights[0] + c.end_face_highlights[0],
            c.side_highlights[1] + c.end_face_highlights[1],
            c.groups[0],
            c.groups[1],
            c.group_matches,
            c.end_face_matches
        ));
        if !r.rejected.is_empty() {
            rejected_ui(ui, r);
        }
        ui.separator();
        if self.stable {
            ui.label("timings hidden (snapshot test)");
        } else {
            ui.label(format!(
                "rectify {:.1} · highlights {:.1} · grouping {:.1} · stereo {:.1} · pose {:.1} · total {:.1} ms",
                t.rectify, t.highlights, t.grouping, t.stereo, t.pose, t.total
            ));
            ui.separator();
            ui.label(format!(
                "result {:.0} ms after the change",
                self.last_latency_ms
            ));
        }
    }

    /// The mean frame time of the last frames (hidden for snapshot tests).
    fn frame_time_ui(&self, ui: &mut egui::Ui) {
        let mean_frame = if self.frame_times_ms.is_empty() {
            0.0
        } else {
            self.frame_times_ms.iter().sum::<f32>() / self.frame_times_ms.len() as f32
        };
        if !self.stable {
            ui.separator();
            ui.label(format!("frame {mean_frame:.1} ms"));
        }
    }

    /// The log, collapsed, errors in red.
    fn log_ui(&self, ui: &mut egui::Ui) {
        egui::CollapsingHeader::new(format!("Log ({})", self.log.len()))
            .id_salt("log")
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .max_height(100.0)
                    .stick_to_bottom(true)
                    .show(ui, |ui| {
                        for l in &self.log {
                            if l.error {
                                ui.colored_label(ERROR_COLOUR, &l.text);
                            } else {
                                ui.label(&l.text);
                            }
                        }
                    });
            });
    }
}

/// How many detections were dropped as no spring; their reasons are formatted only while the
/// label is hovered, not every frame.
fn rejected_ui(ui: &mut egui::Ui, r: &PipelineOutput) {
    ui.label(format!("· {} dropped as no spring", r.rejected.len()))
        .on_hover_ui(|ui| {
            for x in &r.rejected {
                let source = match x.spring.kind {
                    crate::vision::SpringKind::Side => "group",
                    crate::vision::SpringKind::EndFace => "end face",
                };
                ui.label(format!(
                    "left {source} {} (h {:.1} mm, theta {:.0} deg): {}",
                    x.spring.left.source_id, x.spring.height_mm, x.spring.theta_deg, x.reason
                ));
            }
        });
}
