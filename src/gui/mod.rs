//! The workbench: an egui/eframe application over the library. It draws results and edits
//! presets; every computation (images, geometry, explanations) is a library call made on a
//! background thread. Only this module imports egui.

pub mod app;
#[cfg(feature = "genicam")]
pub mod cameras_window;
pub mod detail;
pub mod dialogs;
#[cfg(feature = "genicam")]
pub mod genicam_worker;
pub mod hit;
pub mod panels;
pub mod params_ui;
pub mod picking_panel;
pub mod plots;
pub mod progress;
pub mod robot_panel;
pub mod server_window;
pub mod supervised;
pub mod view;
pub mod worker;
pub mod workflow;

pub use app::{
    PerfReport, SAMPLE_LEFT_PNG, SAMPLE_RIGHT_PNG, SAMPLE_TRUTH_JSON, ScreenshotPlan, StartSource,
    Startup, WorkbenchApp,
};

/// Errors of starting the workbench.
#[derive(Debug, thiserror::Error)]
pub enum GuiError {
    /// No display to open a window on.
    #[error("no display: DISPLAY and WAYLAND_DISPLAY are not set")]
    NoDisplay,
    /// eframe could not open the window.
    #[error("cannot open the window: {0}")]
    Eframe(String),
}

/// A tool window `width_pt` wide (at most 45 % of the screen) that opens at the top right,
/// over the details panel rather than the images.
pub(crate) fn tool_window<'a>(
    title: &'a str,
    ctx: &egui::Context,
    width_pt: f32,
    open: &'a mut bool,
) -> egui::Window<'a> {
    let screen = ctx.content_rect();
    let width_pt = width_pt.min(0.45 * screen.width());
    // Anchored by its top right corner: a window whose content is wider grows to the left,
    // not off the screen.
    egui::Window::new(title)
        .open(open)
        .default_width(width_pt)
        .pivot(egui::Align2::RIGHT_TOP)
        .default_pos(egui::pos2(screen.right() - 16.0, screen.top() + 70.0))
}

/// Whether a window can be opened here (an X11 or Wayland display is set).
#[must_use]
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

/// How the window is painted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Renderer {
    /// OpenGL (eframe's glow back end). On a machine without a GPU, Mesa's llvmpipe paints the
    /// 1600x900 window with every layer on three to four times faster than wgpu on lavapipe
    /// (36-40 against 137 ms a frame, `docs/performance.md`), so it is the default.
    #[default]
    Glow,
    /// wgpu (Vulkan, Metal, DX12 or GL, whichever the machine has).
    Wgpu,
}

/// Opens the workbench window and runs until it is closed (or, with `screenshot`, until the
/// screenshot is saved).
///
/// # Errors
/// [`GuiError::NoDisplay`] without a display, [`GuiError::Eframe`] when the window fails.
pub fn run(
    startup: Startup,
    screenshot: Option<ScreenshotPlan>,
    measure_to: Option<std::path::PathBuf>,
    renderer: Renderer,
) -> Result<(), GuiError> {
    if !display_available() {
        return Err(GuiError::NoDisplay);
    }
    let mut options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("coilpick workbench")
            .with_inner_size([1600.0, 900.0])
            .with_drag_and_drop(true),
        ..Default::default()
    };
    // egui's dithering adds a noise term to every pixel painted, to hide banding in smooth
    // gradients, which the workbench does not draw (its images are 8-bit already). On a
    // software rasteriser it cost 15 % of a frame (docs/performance.md).
    options.dithering = false;
    options.renderer = match renderer {
        Renderer::Glow => eframe::Renderer::Glow,
        Renderer::Wgpu => eframe::Renderer::Wgpu,
    };
    if measure_to.is_some() {
        // Measure our work, not the display's refresh: no waiting for vsync.
        options.wgpu_options.surface.present_mode = eframe::wgpu::PresentMode::AutoNoVsync;
        options.glow_options.vsync = false;
    }
    eframe::run_native(
        "coilpick",
        options,
        Box::new(move |cc| {
            let mut app = WorkbenchApp::new(&cc.egui_ctx, startup);
            app.let_clear_paint_panels();
            match screenshot {
                Some(plan) if plan.tour => app.plan_tour(plan.path),
                Some(plan) => app.plan_screenshot(plan),
                None => {}
            }
            if let Some(path) = measure_to {
                app.plan_measurement(path);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| GuiError::Eframe(e.to_string()))
}
