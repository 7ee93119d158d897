//! The MELFA R3 client against the emulator over a real loopback socket: normal operation,
//! injected faults (dropped connection, controller error, stalled reply) and the safety limits.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::robot::emu::{Emulator, Fault, FaultAction};
use coilpick::robot::melfa::{MelfaClient, MelfaConfig};
use coilpick::robot::sim::{SimArm, SimArmConfig};
use coilpick::robot::{Driver, Gripper, Jog, JogAxis, Pose, RobotError, SafeDriver, Safety};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// An emulator on an ephemeral port; moves run at `time_scale` of real time.
fn emulator(time_scale: f64) -> Emulator {
    let arm = SimArm::new(SimArmConfig {
        time_scale,
        tick_s: 0.001,
        ..SimArmConfig::default()
    });
    Emulator::start("127.0.0.1:0", Arc::new(arm)).unwrap()
}

fn client(emu: &Emulator, read_timeout_s: f64) -> MelfaClient {
    MelfaClient::new(MelfaConfig {
        addr: emu.addr().to_string(),
        read_timeout_s,
        connect_timeout_s: 1.0,
        move_timeout_s: 10.0,
        poll_interval_s: 0.005,
        ..MelfaConfig::default()
    })
}

fn target() -> Pose {
    Pose::new(450.0, -50.0, 200.0, 180.0, 0.0, 90.0)
}

#[test]
fn connect_servo_override_move_read_back_gripper_stop() {
    let emu = emulator(0.01);
    let c = client(&emu, 1.0);
    c.connect().unwrap();
    c.set_servo(true).unwrap();
    c.set_override(20.0).unwrap();
    c.move_linear(&target()).unwrap();
    let st = c.state().unwrap();
    assert_eq!(st.pose, target());
    assert!(st.servo_on && !st.moving);
    assert_eq!(st.override_percent, 20.0);
    assert_eq!(st.error, None);
    assert_eq!(emu.arm().pose(), target());

    c.set_gripper(Gripper::Closed).unwrap();
    assert_eq!(c.state().unwrap().gripper, Gripper::Closed);
    c.set_gripper(Gripper::Open).unwrap();
    assert_eq!(c.state().unwrap().gripper, Gripper::Open);

    c.move_joint(&target().raised(50.0)).unwrap();
    c.jog(Jog {
        axis: JogAxis::X,
        step: -5.0,
    })
    .unwrap();
    assert_eq!(c.state().unwrap().pose.x_mm, 445.0);
    c.home().unwrap();
    assert_eq!(c.state().unwrap().pose, c.home_pose());
    c.stop().unwrap();
    c.disconnect().unwrap();

    let commands = emu.commands();
    for expected in [
        "OPEN=NARCUSR",
        "CNTLON",
        "SRVON",
        "OVRD=20",
        "EXECP1=(450.000,-50.000,200.000,180.000,0.000,90.000)(7,0)",
        "EXECMVS P1",
        "EXECMOV P1",
        "PPOSF",
        "HNDON1",
        "HNDOFF1",
        "STOP",
        "CNTLOFF",
        "CLOSE",
    ] {
        assert!(
            commands.iter().any(|c| c == expected),
            "{expected} not in {commands:?}"
        );
    }
}

#[test]
fn stop_from_another_thread_interrupts_a_move() {
    let emu = emulator(1.0); // real time: 400 mm at 10 % of 1000 mm/s = 4 s
    let c = Arc::new(client(&emu, 1.0));
    c.connect().unwrap();
    c.set_servo(true).unwrap();
    c.set_override(10.0).unwrap();
    let far = Pose::new(400.0, 0.0, 0.0, 180.0, 0.0, 180.0);
    let mover = {
        let c = Arc::clone(&c);
        std::thread::spawn(move || c.move_linear(&far))
    };
    std::thread::sleep(Duration::from_millis(200));
    let t0 = Instant::now();
    c.stop().unwrap();
    let result = mover.join().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    assert!(
        matches!(result, Err(RobotError::Stopped { .. })),
        "{result:?}"
    );
    std::thread::sleep(Duration::from_millis(20));
    let st = c.state().unwrap();
    assert!(!st.moving);
    assert!(st.pose.z_mm > 100.0 && st.pose.z_mm < 400.0, "{}", st.pose);
}

#[test]
fn connection_dropped_mid_move_is_clear_and_reconnect_works() {
    let emu = emulator(1.0); // a 2 s move
    let c = client(&emu, 1.0);
    c.connect().unwrap();
    c.set_servo(true).unwrap();
    c.set_override(10.0).unwrap();
    emu.inject(Fault {
        command: "EXECMVS".to_owned(),
        action: FaultAction::Drop { after_s: 0.1 },
    });
    let e = c.move_linear(&target()).unwrap_err();
    assert!(matches!(e, RobotError::ConnectionDropped { .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.contains("dropped") && text.contains("STATE"), "{text}");
    assert!(!c.is_connected());
    assert_eq!(c.state().unwrap_err(), RobotError::NotConnected);
    // The emulator stopped the arm when the link was lost.
    std::thread::sleep(Duration::from_millis(50));
    assert!(!emu.arm().is_moving());

    c.connect().unwrap();
    c.set_servo(true).unwrap();
    c.set_override(100.0).unwrap();
    c.move_linear(&target()).unwrap();
    assert_eq!(c.state().unwrap().pose, target());
}

#[test]
fn controller_error_surfaces_number_and_errormes_text() {
    let emu = emulator(0.01);
    let c = client(&emu, 1.0);
    c.connect().unwrap();
    c.set_servo(true).unwrap();
    emu.inject(Fault {
        command: "EXECMVS".to_owned(),
        action: FaultAction::Error {
            number: 3810,
            text: "Position is out of range".to_owned(),
        },
    });
    let e = c.move_linear(&target()).unwrap_err();
    assert_eq!(
        e,
        RobotError::Controller {
            command: "EXECMVS P1".to_owned(),
            number: 3810,
            text: "Position is out of range".to_owned(),
        }
    );
    let text = e.to_string();
    assert!(
        text.contains("3810") && text.contains("out of range"),
        "{text}"
    );
    assert!(emu.commands().iter().any(|c| c == "ERRORMES3810"));
    // The error shows in the state, and the connection is still usable.
    let st = c.state().unwrap();
    assert_eq!(st.error.as_deref(), Some("3810: Position is out of range"));
    c.move_linear(&target()).unwrap();

    // The emulator's own refusal: a move with the servo off.
    c.set_servo(false).unwrap();
    let e = c.move_linear(&target().raised(10.0)).unwrap_err();
    assert!(
        matches!(&e, RobotError::Controller { number: 2000, text, .. } if text == "servo is off"),
        "{e:?}"
    );
}

#[test]
fn stalled_reply_times_out_within_the_configured_time() {
    let emu = emulator(0.01);
    let c = client(&emu, 0.3);
    c.connect().unwrap();
    emu.inject(Fault {
        command: "PPOSF".to_owned(),
        action: FaultAction::Stall { for_s: 5.0 },
    });
    let t0 = Instant::now();
    let e = c.state().unwrap_err();
    let elapsed = t0.elapsed();
    assert!(
        matches!(&e, RobotError::Timeout { command, timeout_s } if command == "PPOSF" && (*timeout_s - 0.3).abs() < 1e-9),
        "{e:?}"
    );
    assert!(
        elapsed >= Duration::from_millis(250) && elapsed < Duration::from_millis(1500),
        "{elapsed:?}"
    );
    assert!(e.to_string().contains("within 0.30 s"), "{e}");
    assert!(!c.is_connected());
    c.connect().unwrap();
    assert_eq!(c.state().unwrap().pose, c.home_pose());
}

#[test]
fn target_outside_the_workspace_is_refused_before_anything_is_sent() {
    let emu = emulator(0.01);
    let safe = SafeDriver::new(client(&emu, 1.0), Safety::default()).unwrap();
    safe.connect().unwrap();
    safe.set_servo(true).unwrap();
    let e = safe.set_override(50.0).unwrap_err();
    assert!(e.to_string().contains("cap 30.0 %"), "{e}");
    safe.set_override(30.0).unwrap();

    let outside = Pose::new(450.0, -50.0, 650.0, 180.0, 0.0, 90.0);
    let before = emu.commands().len();
    let e = safe.move_linear(&outside).unwrap_err();
    assert!(matches!(e, RobotError::OutsideLimits(_)), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains("z = 650.00 mm") && text.contains("500.00 mm"),
        "{text}"
    );
    let e = safe
        .move_joint(&Pose {
            x_mm: 100.0,
            ..outside
        })
        .unwrap_err();
    assert!(e.to_string().contains("x = 100.00 mm"), "{e}");
    let e = safe
        .jog(Jog {
            axis: JogAxis::Z,
            step: 25.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("jog step z = 25.00 mm"), "{e}");
    let sent = &emu.commands()[before..];
    assert!(
        sent.iter().all(|c| !c.starts_with("EXEC")),
        "move commands sent: {sent:?}"
    );

    // Inside the limits the move goes through.
    safe.move_linear(&target()).unwrap();
    assert_eq!(emu.arm().pose(), target());
}
