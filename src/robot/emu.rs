//! An emulator of the MELFA R3 protocol (`docs/formats.md`), backed by a [`SimArm`]: the
//! counterpart of [`super::melfa::MelfaClient`] for tests and for trying the client without a
//! controller (`coilpick robot-emu`). It is not a faithful controller: it answers the requests
//! the client sends, with the reply layouts the client reads, and uses error numbers of its
//! own (listed in `docs/formats.md`).
//!
//! Faults can be injected for tests ([`Fault`]): drop the connection after a request, refuse a
//! request with an error number, or stall a reply. When a connection ends while the arm moves,
//! the emulator stops the arm (as a controller whose external-control link is lost).

use super::sim::SimArm;
use super::{Driver, Gripper, Pose};
use std::collections::BTreeMap;
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What an injected fault does.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultAction {
    /// Handle the request and reply normally, then close the connection after `after_s`
    /// seconds without reading or answering anything more (a cable pulled mid-move).
    Drop {
        /// Delay after the reply, seconds.
        after_s: f64,
    },
    /// Refuse the request with `QeR<number>`; `ERRORMES<number>` then answers `text`.
    Error {
        /// The error number replied.
        number: u32,
        /// The text of `ERRORMES`.
        text: String,
    },
    /// Wait `for_s` seconds before handling and answering the request.
    Stall {
        /// The delay, seconds.
        for_s: f64,
    },
}

/// A one-shot fault: applies to the next request whose command starts with `command`.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Prefix of the command it applies to, e.g. `EXECMVS`, `PPOSF`.
    pub command: String,
    /// What happens.
    pub action: FaultAction,
}

/// The emulator's own error numbers.
pub mod errno {
    /// Unknown command.
    pub const UNKNOWN_COMMAND: u32 = 1000;
    /// A request that cannot be parsed.
    pub const BAD_FORMAT: u32 = 1001;
    /// A move with the servo off.
    pub const SERVO_OFF: u32 = 2000;
    /// A move while another is in progress.
    pub const BUSY: u32 = 2001;
    /// A move to a position variable never set.
    pub const UNDEFINED_POSITION: u32 = 2002;
    /// An override outside 1..=100.
    pub const BAD_OVERRIDE: u32 = 2003;
}

fn builtin_text(number: u32) -> Option<&'static str> {
    Some(match number {
        errno::UNKNOWN_COMMAND => "unknown command",
        errno::BAD_FORMAT => "the request cannot be parsed",
        errno::SERVO_OFF => "servo is off",
        errno::BUSY => "a move is in progress",
        errno::UNDEFINED_POSITION => "position variable not defined",
        errno::BAD_OVERRIDE => "override out of range (1 to 100)",
        _ => return None,
    })
}

struct Shared {
    arm: Arc<SimArm>,
    faults: Mutex<Vec<Fault>>,
    commands: Mutex<Vec<String>>,
    texts: Mutex<BTreeMap<u32, String>>,
    last_error: Mutex<u32>,
    shutdown: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running emulator: a listening socket and one thread per connection. Shut down on drop.
pub struct Emulator {
    addr: SocketAddr,
    shared: Arc<Shared>,
    accept: Option<JoinHandle<()>>,
}

impl Emulator {
    /// Listens on `bind` (`127.0.0.1:0` for an ephemeral port) and serves `arm`.
    ///
    /// # Errors
    /// When the socket cannot be bound.
    pub fn start(bind: &str, arm: Arc<SimArm>) -> std::io::Result<Self> {
        let listener = TcpListener::bind(bind)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        // The simulated arm is always "connected" to its emulated controller.
        let _ = arm.connect();
        let shared = Arc::new(Shared {
            arm,
            faults: Mutex::new(Vec::new()),
            commands: Mutex::new(Vec::new()),
            texts: Mutex::new(BTreeMap::new()),
            last_error: Mutex::new(0),
            shutdown: AtomicBool::new(false),
        });
        let accept = {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || accept_loop(&listener, &shared))
        };
        Ok(Self {
            addr,
            shared,
            accept: Some(accept),
        })
    }

    /// The address listened on.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The simulated arm behind the emulator.
    #[must_use]
    pub fn arm(&self) -> &Arc<SimArm> {
        &self.shared.arm
    }

    /// Queues a one-shot fault.
    pub fn inject(&self, fault: Fault) {
        lock(&self.shared.faults).push(fault);
    }

    /// Every command received so far (the part after `<robot>;<slot>;`), oldest first.
    #[must_use]
    pub fn commands(&self) -> Vec<String> {
        lock(&self.shared.commands).clone()
    }

    /// Blocks until the emulator is shut down (from another thread or by the process ending).
    pub fn wait(mut self) {
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }

    /// Stops accepting and closes every connection (within about 0.1 s).
    pub fn shutdown(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.shutdown.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                let shared = Arc::clone(shared);
                std::thread::spawn(move || serve(stream, &shared));
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// Sleeps `s` seconds in short pieces; false when the emulator shuts down meanwhile.
fn sleep_unless_shutdown(shared: &Shared, s: f64) -> bool {
    let end = Instant::now() + Duration::from_secs_f64(s.max(0.0));
    while Instant::now() < end {
        if shared.shutdown.load(Ordering::SeqCst) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5).min(end - Instant::now()));
    }
    true
}

fn serve(mut stream: TcpStream, shared: &Shared) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let mut positions: BTreeMap<String, Pose> = BTreeMap::new();
    let mut pending: Vec<u8> = Vec::new();
    let mut buf = [0u8; 512];
    'conn: while !shared.shutdown.load(Ordering::SeqCst) {
        let n = match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => break,
        };
        pending.extend_from_slice(&buf[..n]);
        while let Some(end) = pending.iter().position(|&b| b == b'\r' || b == b'\n') {
            let line: Vec<u8> = pending.drain(..=end).collect();
            let line = String::from_utf8_lossy(&line).trim().to_owned();
            if line.is_empty() {
                continue;
            }
            let command = line.splitn(3, ';').nth(2).unwrap_or("").to_owned();
            lock(&shared.commands).push(command.clone());
            let fault = {
                let mut faults = lock(&shared.faults);
                faults
                    .iter()
                    .position(|f| command.starts_with(&f.command))
                    .map(|i| faults.remove(i))
            };
            let mut drop_after_s = None;
            let reply = match fault.map(|f| f.action) {
                Some(FaultAction::Error { number, text }) => {
                    lock(&shared.texts).insert(number, text);
                    *lock(&shared.last_error) = number;
                    format!("QeR{number:04}")
                }
                Some(FaultAction::Stall { for_s }) => {
                    if !sleep_unless_shutdown(shared, for_s) {
                        break 'conn;
                    }
                    handle(shared, &mut positions, &line, &command)
                }
                Some(FaultAction::Drop { after_s }) => {
                    drop_after_s = Some(after_s);
                    handle(shared, &mut positions, &line, &command)
                }
                None => handle(shared, &mut positions, &line, &command),
            };
            if stream.write_all(format!("{reply}\r").as_bytes()).is_err() {
                break 'conn;
            }
            if let Some(after_s) = drop_after_s {
                sleep_unless_shutdown(shared, after_s);
                break 'conn;
            }
            if command == "CLOSE" {
                break 'conn;
            }
        }
    }
    let _ = stream.shutdown(Shutdown::Both);
    if shared.arm.is_moving() {
        let _ = shared.arm.stop();
    }
}

fn refuse(shared: &Shared, number: u32) -> String {
    *lock(&shared.last_error) = number;
    format!("QeR{number:04}")
}

/// Parses `(x,y,z,a,b,c)` with an optional `(fl1,fl2)` after it.
fn parse_position(text: &str) -> Option<Pose> {
    let inner = text.trim().strip_prefix('(')?;
    let inner = &inner[..inner.find(')')?];
    let values: Vec<f64> = inner
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    let v: [f64; 6] = values.get(..6)?.try_into().ok()?;
    v.iter().all(|x| x.is_finite()).then(|| Pose::from_array(v))
}

fn handle(
    shared: &Shared,
    positions: &mut BTreeMap<String, Pose>,
    line: &str,
    command: &str,
) -> String {
    let arm = &shared.arm;
    if line.splitn(3, ';').count() < 3 {
        return refuse(shared, errno::BAD_FORMAT);
    }
    let ok = "QoK".to_owned();
    match command {
        "CNTLON" | "CNTLOFF" | "CLOSE" => return ok,
        "SRVON" | "SRVOFF" => {
            let _ = arm.set_servo(command == "SRVON");
            return ok;
        }
        "STOP" => {
            let _ = arm.stop();
            return ok;
        }
        "HNDON1" | "HNDOFF1" => {
            let g = if command == "HNDON1" {
                Gripper::Closed
            } else {
                Gripper::Open
            };
            let _ = arm.set_gripper(g);
            return ok;
        }
        "PPOSF" => {
            let p = arm.pose();
            return format!(
                "QoKX;{:.2};Y;{:.2};Z;{:.2};A;{:.2};B;{:.2};C;{:.2};L1;0.00;;7,0;100;0.00;00000000",
                p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg
            );
        }
        "STATE" => {
            let st = arm.state().unwrap_or_default();
            return format!(
                "QoKSRV={};MOV={};OVRD={};HND={};ERR={}",
                u8::from(st.servo_on),
                u8::from(st.moving),
                st.override_percent.round(),
                u8::from(st.gripper == Gripper::Closed),
                *lock(&shared.last_error)
            );
        }
        _ => {}
    }
    if command.starts_with("OPEN=") {
        return ok;
    }
    if let Some(n) = command.strip_prefix("ERRORMES") {
        let Ok(n) = n.trim().parse::<u32>() else {
            return refuse(shared, errno::BAD_FORMAT);
        };
        let text = lock(&shared.texts)
            .get(&n)
            .cloned()
            .or_else(|| builtin_text(n).map(str::to_owned))
            .unwrap_or_default();
        return format!("QoK{text}");
    }
    if let Some(v) = command.strip_prefix("OVRD=") {
        return match v.trim().parse::<f64>() {
            Ok(p) if (1.0..=100.0).contains(&p) && arm.set_override(p).is_ok() => ok,
            _ => refuse(shared, errno::BAD_OVERRIDE),
        };
    }
    if let Some(rest) = command.strip_prefix("EXEC") {
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if !name.starts_with('P') {
                return refuse(shared, errno::UNKNOWN_COMMAND);
            }
            let Some(pose) = parse_position(value) else {
                return refuse(shared, errno::BAD_FORMAT);
            };
            positions.insert(name.to_owned(), pose);
            return ok;
        }
        let (linear, var) = if let Some(v) = rest.strip_prefix("MVS ") {
            (true, v)
        } else if let Some(v) = rest.strip_prefix("MOV ") {
            (false, v)
        } else {
            return refuse(shared, errno::UNKNOWN_COMMAND);
        };
        let Some(target) = positions.get(var.trim()).copied() else {
            return refuse(shared, errno::UNDEFINED_POSITION);
        };
        let st = arm.state().unwrap_or_default();
        if !st.servo_on {
            return refuse(shared, errno::SERVO_OFF);
        }
        if st.moving {
            return refuse(shared, errno::BUSY);
        }
        *lock(&shared.last_error) = 0;
        let arm = Arc::clone(arm);
        std::thread::spawn(move || {
            // The outcome is visible through STATE and PPOSF.
            let _ = if linear {
                arm.move_linear(&target)
            } else {
                arm.move_joint(&target)
            };
        });
        // Acknowledge once the motion has started, so that STATE shows it moving.
        let t0 = Instant::now();
        while !shared.arm.is_moving()
            && shared.arm.pose() != target
            && t0.elapsed() < Duration::from_millis(200)
        {
            std::thread::sleep(Duration::from_micros(200));
        }
        return ok;
    }
    refuse(shared, errno::UNKNOWN_COMMAND)
}
