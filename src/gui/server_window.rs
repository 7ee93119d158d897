//! The "Vision server" window: the workbench attached to a running `coilpick serve` as a
//! read-only client (`serve::watch`), showing the server's state, each trigger's overlay (the
//! detections and the chosen grasp, as the server drew them) and the requests as they come;
//! a trigger's pair can be opened in the workbench to analyse it.

use crate::serve::watch::{Watch, WatchSnapshot, WatchedTrigger};
use std::sync::Arc;

/// The window's state.
pub struct ServerPanel {
    /// Whether the window is shown.
    pub open: bool,
    /// The server's line-protocol address.
    pub addr: String,
    /// The watch while attached.
    watch: Option<Watch>,
    /// The last snapshot taken, and its revision.
    seen: Option<(u64, WatchSnapshot)>,
    /// The overlay's texture and the trigger it shows.
    texture: Option<(u64, egui::TextureHandle)>,
}

impl Default for ServerPanel {
    fn default() -> Self {
        Self {
            open: false,
            addr: "127.0.0.1:5020".to_owned(),
            watch: None,
            seen: None,
            texture: None,
        }
    }
}

impl ServerPanel {
    /// Attaches to the server at `addr`; `wake` repaints the workbench on news.
    pub fn attach(&mut self, addr: &str, wake: impl Fn() + Send + 'static) {
        self.addr = addr.to_owned();
        self.watch = Some(Watch::attach(addr, wake));
        self.seen = None;
        self.texture = None;
    }

    /// Whether a watch is running.
    #[must_use]
    pub fn attached(&self) -> bool {
        self.watch.is_some()
    }

    /// The newest snapshot, taken from the watch only when it changed.
    fn refresh(&mut self) {
        let Some(w) = &self.watch else {
            return;
        };
        let revision = w.revision();
        if self.seen.as_ref().is_none_or(|(r, _)| *r != revision) {
            self.seen = Some((revision, w.snapshot()));
        }
    }
}

/// What the window asks of the workbench.
pub enum ServerAction {
    /// Open this trigger's pair as the current frame.
    OpenPair(Arc<WatchedTrigger>),
    /// Attach to the address in the field.
    Attach,
}

/// Shows the window; what the operator asked for.
pub fn server_window_ui(ctx: &egui::Context, panel: &mut ServerPanel) -> Option<ServerAction> {
    panel.refresh();
    let mut action = None;
    let mut open = panel.open;
    crate::gui::tool_window("Vision server", ctx, 560.0, &mut open).show(ctx, |ui| {
        ui.horizontal(|ui| {
            ui.label("server");
            ui.add_enabled(
                panel.watch.is_none(),
                egui::TextEdit::singleline(&mut panel.addr).desired_width(160.0),
            )
            .on_hover_text("the line-protocol address of `coilpick serve` (--bind)");
            if panel.watch.is_some() {
                if ui.button("Detach").clicked() {
                    panel.watch = None;
                    panel.seen = None;
                }
            } else if ui
                .button("Attach")
                .on_hover_text("follow the server read-only: its state, triggers and requests")
                .clicked()
            {
                action = Some(ServerAction::Attach);
            }
        });
        let Some((_, snap)) = &panel.seen else {
            ui.label("not attached: start `coilpick serve`, then Attach");
            return;
        };
        if snap.connected {
            if snap.status.trim().is_empty() {
                ui.label("connected · waiting for the server's state");
            } else {
                ui.label(format!("connected · {}", snap.status));
            }
        } else {
            let why = snap.error.as_deref().unwrap_or("connecting…");
            ui.colored_label(ui.visuals().warn_fg_color, format!("not connected: {why}"));
        }
        if let Some(t) = &snap.trigger {
            trigger_ui(ui, &mut panel.texture, t, &mut action);
        } else if snap.connected {
            ui.label("no trigger yet");
        }
        ui.separator();
        ui.label(format!("requests ({} shown, newest last)", snap.log.len()));
        egui::ScrollArea::vertical()
            .max_height(180.0)
            .stick_to_bottom(true)
            .show(ui, |ui| {
                for line in &snap.log {
                    ui.label(egui::RichText::new(line).monospace().small());
                }
            });
    });
    panel.open = open;
    action
}

/// The trigger's overlay, fitted to the window's width, and the button that opens its pair.
fn trigger_ui(
    ui: &mut egui::Ui,
    texture: &mut Option<(u64, egui::TextureHandle)>,
    t: &Arc<WatchedTrigger>,
    action: &mut Option<ServerAction>,
) {
    if texture.as_ref().is_none_or(|(id, _)| *id != t.id) {
        let size = [t.overlay.width() as usize, t.overlay.height() as usize];
        let image = egui::ColorImage::from_rgb(size, t.overlay.as_raw());
        let handle = ui
            .ctx()
            .load_texture("server-overlay", image, egui::TextureOptions::LINEAR);
        *texture = Some((t.id, handle));
    }
    ui.horizontal(|ui| {
        ui.label(format!("trigger {}", t.id));
        if ui
            .button("Open this pair in the workbench")
            .on_hover_text("detect it here with the workbench's preset, to look into it")
            .clicked()
        {
            *action = Some(ServerAction::OpenPair(Arc::clone(t)));
        }
    });
    if let Some((_, handle)) = texture {
        let width = ui.available_width();
        let [w, h] = handle.size();
        let height = width * h as f32 / w.max(1) as f32;
        ui.add(egui::Image::new((handle.id(), egui::vec2(width, height))));
    }
}
