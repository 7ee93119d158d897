//! `coilpick robot-emu`: the MELFA R3 emulator backed by the simulated arm.

use anyhow::{Context, Result};
use clap::Args;
use coilpick::robot::emu::Emulator;
use coilpick::robot::sim::{SimArm, SimArmConfig};
use std::io::Write;
use std::sync::Arc;

/// `coilpick robot-emu`.
#[derive(Args)]
pub struct RobotEmuArgs {
    /// TCP port to listen on (the R3 protocol's default is 10001; 0 picks a free one).
    #[arg(long, default_value_t = 10001)]
    port: u16,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    bind: String,
    /// Cartesian speed of the simulated arm at 100 % override, mm/s.
    #[arg(allow_negative_numbers = true, long, default_value_t = SimArmConfig::default().max_speed_mm_s)]
    speed_mm_s: f64,
    /// Real seconds per simulated second (0.1 runs moves ten times faster).
    #[arg(allow_negative_numbers = true, long, default_value_t = SimArmConfig::default().time_scale)]
    time_scale: f64,
}

/// Runs the emulator until the process is interrupted.
pub fn run(args: &RobotEmuArgs) -> Result<()> {
    anyhow::ensure!(
        args.speed_mm_s.is_finite() && args.speed_mm_s > 0.0,
        "--speed-mm-s must be a positive number, got {}",
        args.speed_mm_s
    );
    anyhow::ensure!(
        args.time_scale.is_finite() && args.time_scale > 0.0,
        "--time-scale must be a positive number, got {}",
        args.time_scale
    );
    let arm = SimArm::new(SimArmConfig {
        max_speed_mm_s: args.speed_mm_s,
        time_scale: args.time_scale,
        ..SimArmConfig::default()
    });
    let bind = format!("{}:{}", args.bind, args.port);
    let emu = Emulator::start(&bind, Arc::new(arm))
        .with_context(|| format!("cannot listen on {bind}"))?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "coilpick robot-emu: MELFA R3 emulator (simulated arm) listening on {}; Ctrl+C to quit",
        emu.addr()
    )?;
    out.flush()?;
    drop(out);
    emu.wait();
    Ok(())
}
