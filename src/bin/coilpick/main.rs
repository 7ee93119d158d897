//! The `coilpick` command line: a thin face over the library. This file holds the command
//! tree, the dispatch and the error contract (one line on stderr, exit code 2); each command
//! group lives in its own file.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod calib;
#[cfg(feature = "genicam")]
mod cameras;
mod detect;
mod eval;
mod fit;
#[cfg(feature = "gui")]
mod gui;
mod output;
mod robot;
mod serve;
mod setup;
mod sim;
mod trial;

/// Stereo-vision recognition and picking of coil springs (see README.md).
#[derive(Parser)]
#[command(name = "coilpick", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Detect springs in a stereo pair and print the detection JSON on stdout.
    Detect(detect::DetectArgs),
    /// Calibration files: import from OpenCV, show, fit the robot's pose.
    #[command(subcommand)]
    Calib(calib::CalibCommand),
    /// Calibrate the stereo rig from chessboard pairs (leftNN / rightNN images).
    Calibrate(calib::CalibrateArgs),
    /// Draw a schematic scene of springs at known poses (for tests; not the physical renderer).
    Sketch(sim::SketchArgs),
    /// Render a scene of the simulated cell: left.png, right.png and truth.json.
    Sim(sim::SimArgs),
    /// Judge detection on simulated scenes: recall, precision, position and angle errors.
    Eval(eval::EvalArgs),
    /// Fit the parallax correction a, b, c of equation (8) to samples of the simulated cell.
    Fit(fit::FitArgs),
    /// The paper's bin-picking experiment in the simulated cell: detect, plan, pick, repeat.
    Trial(trial::TrialArgs),
    /// Run detection on the bundled sample pair and print the springs found.
    Demo,
    /// Open the workbench (the default without a command).
    #[cfg(feature = "gui")]
    Gui(gui::GuiArgs),
    /// Emulate a MELFA controller (R3 protocol over TCP) with the simulated arm.
    RobotEmu(robot::RobotEmuArgs),
    /// Serve detections and picks to a robot program over a TCP line protocol.
    Serve(serve::ServeArgs),
    /// List the GenICam cameras (GigE Vision, USB3 Vision) reachable now.
    #[cfg(feature = "genicam")]
    Cameras(cameras::CamerasArgs),
    /// Capture triggered pairs from two GenICam cameras into a folder of leftNN/rightNN images.
    #[cfg(feature = "genicam")]
    Capture(cameras::CaptureArgs),
    /// Write the built-in calibration and preset (the paper's) to files, to start editing from.
    Defaults(calib::DefaultsArgs),
}

/// The chain of causes on one line, leaving out causes that an outer message already quotes.
fn one_line(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string().replace('\n', " ");
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

/// Opens the workbench; without a display, says so and runs the headless demo instead.
#[cfg(feature = "gui")]
fn workbench(args: &gui::GuiArgs) -> anyhow::Result<()> {
    if !coilpick::gui::display_available() {
        eprintln!(
            "coilpick: no display (DISPLAY and WAYLAND_DISPLAY are unset), so the workbench \
             cannot open. Headless, use the CLI: `coilpick demo` (running it now), \
             `coilpick detect --left L --right R`, `coilpick eval --generate 5`; or run the \
             workbench on a virtual display: `xvfb-run -s \"-screen 0 1600x900x24\" coilpick`."
        );
        return detect::demo();
    }
    gui::run(args)
}

/// Without the workbench (built with `--no-default-features`): says so and runs the demo.
#[cfg(not(feature = "gui"))]
fn no_workbench() -> anyhow::Result<()> {
    eprintln!(
        "coilpick: this build has no workbench (built without the `gui` feature); running the \
         headless demo. See `coilpick --help` for the commands."
    );
    detect::demo()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Detect(args)) => detect::run(args),
        Some(Command::Calib(cmd)) => calib::run(cmd),
        Some(Command::Calibrate(args)) => calib::calibrate(args),
        Some(Command::Sketch(args)) => sim::sketch(args),
        Some(Command::Sim(args)) => sim::run(args),
        Some(Command::Eval(args)) => eval::run(args),
        Some(Command::Fit(args)) => fit::run(args),
        Some(Command::Trial(args)) => trial::run(args),
        Some(Command::Demo) => detect::demo(),
        #[cfg(feature = "gui")]
        Some(Command::Gui(args)) => workbench(args),
        Some(Command::RobotEmu(args)) => robot::run(args),
        Some(Command::Serve(args)) => serve::run(args),
        Some(Command::Defaults(args)) => calib::write_defaults(args),
        #[cfg(feature = "genicam")]
        Some(Command::Cameras(args)) => cameras::list(args),
        #[cfg(feature = "genicam")]
        Some(Command::Capture(args)) => cameras::capture(args),
        #[cfg(feature = "gui")]
        None => workbench(&gui::GuiArgs::default()),
        #[cfg(not(feature = "gui"))]
        None => no_workbench(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A closed stdout (`coilpick demo | head`) is not an error of ours.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            eprintln!("coilpick: error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}
