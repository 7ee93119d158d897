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

/// A raw R3 connection, for requests the client would never send.
struct Raw {
    stream: std::net::TcpStream,
    reader: std::io::BufReader<std::net::TcpStream>,
}

impl Raw {
    fn open(emu: &Emulator) -> Self {
        let stream = std::net::TcpStream::connect(emu.addr()).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        let reader = std::io::BufReader::new(stream.try_clone().unwrap());
        Self { stream, reader }
    }

    fn send(&mut self, bytes: &[u8]) {
        use std::io::Write;
        self.stream.write_all(bytes).unwrap();
    }

    /// Sends one request and returns its reply (without the CR).
    fn ask(&mut self, line: &str) -> String {
        self.send(format!("{line}\r").as_bytes());
        self.reply()
    }

    fn reply(&mut self) -> String {
        use std::io::BufRead;
        let mut buf = Vec::new();
        self.reader.read_until(b'\r', &mut buf).unwrap();
        String::from_utf8(buf).unwrap().trim().to_owned()
    }

    /// Takes control and switches the servo on.
    fn take_control(&mut self) {
        assert_eq!(self.ask("1;1;OPEN=NARCUSR"), "QoK");
        assert_eq!(self.ask("1;1;CNTLON"), "QoK");
        assert_eq!(self.ask("1;1;SRVON"), "QoK");
    }
}

#[test]
fn only_the_controlling_connection_moves_the_robot_and_any_may_read_and_stop() {
    let emu = emulator(0.2);
    let mut a = Raw::open(&emu);
    let mut b = Raw::open(&emu);
    // Control needs OPEN first, then CNTLON; one owner at a time.
    assert_eq!(b.ask("1;1;CNTLON"), "QeR3002");
    a.take_control();
    assert!(emu.controlled());
    assert_eq!(b.ask("1;1;OPEN=NARCUSR"), "QoK");
    assert_eq!(b.ask("1;1;CNTLON"), "QeR3001");
    for refused in [
        "1;1;SRVOFF",
        "1;1;OVRD=100",
        "1;1;HNDON1",
        "1;9;EXECP1=(450.000,0.000,200.000,180.000,0.000,0.000)(7,0)",
        "1;9;EXECMVS P1",
        "1;1;CNTLOFF",
    ] {
        assert_eq!(b.ask(refused), "QeR3000", "{refused}");
    }
    // The reason, for whoever asks.
    assert!(b.ask("1;1;ERRORMES3000").contains("does not control"));
    // The owner moves; the other reads the state, and its hanging up changes nothing.
    assert_eq!(
        a.ask("1;9;EXECP1=(450.000,-100.000,150.000,180.000,0.000,0.000)(7,0)"),
        "QoK"
    );
    assert_eq!(a.ask("1;9;EXECMVS P1"), "QoK");
    assert!(b.ask("1;1;STATE").contains("MOV=1"));
    assert!(b.ask("1;1;PPOSF").starts_with("QoKX;"));
    let c = std::net::TcpStream::connect(emu.addr()).unwrap();
    drop(c);
    drop(b);
    std::thread::sleep(Duration::from_millis(150));
    assert!(
        emu.arm().is_moving(),
        "another client's hang-up stopped the move"
    );
    // A second move while the first runs is refused.
    assert_eq!(a.ask("1;9;EXECMVS P1"), "QeR2001");
    // STOP from any connection stops it, as a teach pendant's stop does.
    let mut pendant = Raw::open(&emu);
    assert_eq!(pendant.ask("1;1;STOP"), "QoK");
    std::thread::sleep(Duration::from_millis(50));
    assert!(!emu.arm().is_moving());
    assert_ne!(emu.arm().pose().y_mm, -100.0, "stopped short of the target");
}

#[test]
fn the_owners_disconnect_stops_its_move_and_frees_control() {
    let emu = emulator(0.2);
    let mut a = Raw::open(&emu);
    a.take_control();
    assert_eq!(
        a.ask("1;9;EXECP1=(450.000,-100.000,150.000,180.000,0.000,0.000)(7,0)"),
        "QoK"
    );
    assert_eq!(a.ask("1;9;EXECMVS P1"), "QoK");
    drop(a);
    let t0 = Instant::now();
    while emu.arm().is_moving() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!emu.arm().is_moving());
    assert!(!emu.controlled());
    let mut b = Raw::open(&emu);
    b.take_control();
}

#[test]
fn the_emulator_refuses_what_a_controller_refuses() {
    let emu = emulator(0.001);
    let mut a = Raw::open(&emu);
    a.take_control();
    // Robot and slot fields: robot 1, slots 1 to 32.
    assert_eq!(a.ask("2;1;STATE"), "QeR1002");
    assert_eq!(a.ask("1;99;STATE"), "QeR1002");
    assert_eq!(a.ask("x;1;STATE"), "QeR1002");
    assert_eq!(a.ask("STATE"), "QeR1001");
    // Targets beyond the arm's reach or with absurd angles never reach the arm.
    for (line, code) in [
        ("1;9;EXECP1=(100000,0,0,180,0,0)(7,0)", "QeR2004"),
        ("1;9;EXECP1=(0,0,200,180,0,0)(7,0)", "QeR2004"),
        ("1;9;EXECP1=(450,0,5000,180,0,0)(7,0)", "QeR2004"),
        ("1;9;EXECP1=(450,0,200,1e308,0,0)(7,0)", "QeR2005"),
        ("1;9;EXECP1=(450,0,200,NaN,0,0)(7,0)", "QeR1001"),
        ("1;9;EXECP1=(450,0,200)(7,0)", "QeR1001"),
        ("1;9;EXECQ1=(450,0,200,180,0,0)(7,0)", "QeR1000"),
        ("1;9;EXECMVS P7", "QeR2002"),
        ("1;1;OVRD=0", "QeR2003"),
        ("1;1;OVRD=1e9", "QeR2003"),
        ("1;1;FLY", "QeR1000"),
    ] {
        assert_eq!(a.ask(line), code, "{line}");
    }
    assert_eq!(emu.arm().pose(), SimArmConfig::default().home);
    // Servo off: no move.
    assert_eq!(a.ask("1;9;EXECP1=(450,0,200,180,0,0)(7,0)"), "QoK");
    assert_eq!(a.ask("1;1;SRVOFF"), "QoK");
    assert_eq!(a.ask("1;9;EXECMVS P1"), "QeR2000");
}

#[test]
fn over_long_lines_and_request_floods_are_bounded() {
    let arm = Arc::new(SimArm::new(SimArmConfig {
        time_scale: 0.001,
        tick_s: 0.001,
        ..SimArmConfig::default()
    }));
    let config = coilpick::robot::emu::EmuConfig {
        max_logged_commands: 100,
        max_positions: 4,
        max_connections: 3,
        ..coilpick::robot::emu::EmuConfig::default()
    };
    let emu = Emulator::start_with("127.0.0.1:0", arm, config).unwrap();
    let mut a = Raw::open(&emu);
    // 4 MB without a CR: refused once, skipped to its end, fast; the connection still works.
    let t0 = Instant::now();
    a.send(&vec![b'X'; 4 << 20]);
    a.send(b"\r");
    assert_eq!(a.reply(), "QeR1001");
    assert!(t0.elapsed() < Duration::from_secs(3), "{:?}", t0.elapsed());
    assert!(a.ask("1;1;STATE").starts_with("QoKSRV="));
    // The log keeps the newest requests only.
    for _ in 0..300 {
        a.ask("1;1;STATE");
    }
    assert_eq!(emu.commands().len(), 100);
    // A connection holds a bounded number of position variables.
    a.take_control();
    for k in 1..=4 {
        assert_eq!(
            a.ask(&format!("1;9;EXECP{k}=(450,0,200,180,0,0)(7,0)")),
            "QoK"
        );
    }
    assert_eq!(a.ask("1;9;EXECP5=(450,0,200,180,0,0)(7,0)"), "QeR2006");
    assert_eq!(a.ask("1;9;EXECP4=(460,0,200,180,0,0)(7,0)"), "QoK");
    // Connections beyond the limit are closed at once.
    let _b = Raw::open(&emu);
    let _c = Raw::open(&emu);
    std::thread::sleep(Duration::from_millis(50));
    let mut d = Raw::open(&emu);
    use std::io::Read;
    let mut byte = [0u8; 1];
    d.send(b"1;1;STATE\r");
    let n = d.stream.read(&mut byte).unwrap_or(0);
    assert_eq!(n, 0, "a fourth connection is served");
    assert!(a.ask("1;1;STATE").starts_with("QoKSRV="));
}

#[test]
fn the_safety_limits_refuse_absurd_orientations_on_the_client_side() {
    let safety = Safety::default();
    let ok = Pose::new(450.0, 0.0, 200.0, 180.0, 0.0, -90.0);
    assert!(safety.check_target(&ok).is_ok());
    for bad in [
        Pose::new(450.0, 0.0, 200.0, 1e308, 0.0, 0.0),
        Pose::new(450.0, 0.0, 200.0, 180.0, -361.0, 0.0),
        Pose::new(450.0, 0.0, 200.0, 180.0, 0.0, f64::NAN),
    ] {
        let e = safety.check_target(&bad).unwrap_err();
        assert!(matches!(e, RobotError::OutsideLimits(_)), "{e}");
    }
}
