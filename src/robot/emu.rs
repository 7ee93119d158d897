//! An emulator of the MELFA R3 protocol (`docs/formats.md`), backed by a [`SimArm`]: the
//! counterpart of [`super::melfa::MelfaClient`] for tests and for trying the client without a
//! controller (`coilpick robot-emu`). It answers the requests the client sends, with the reply
//! layouts the client reads, and uses error numbers of its own (listed in `docs/formats.md`).
//!
//! It behaves as a controller with one owner: the connection that sent `OPEN=` and then
//! `CNTLON` controls the robot until `CNTLOFF`, `CLOSE` or its disconnect. Any other connection
//! may read (`STATE`, `PPOSF`, `ERRORMES`) and is refused everything else with
//! [`errno::NOT_OWNER`]; `STOP` is accepted from any connection, as a teach pendant's stop is. A
//! disconnect stops the robot only when the owner's connection ends. Targets outside the arm's
//! reach ([`EmuLimits`]) are refused before the arm moves; lines are at most
//! [`EmuConfig::max_line_bytes`] long, and what the emulator keeps per connection and in its
//! log is bounded.
//!
//! Faults can be injected for tests ([`Fault`]): drop the connection after a request, refuse a
//! request with an error number, or stall a reply.

use super::sim::SimArm;
use super::{Driver, Gripper, Pose};
use std::collections::{BTreeMap, VecDeque};
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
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
    /// A request that cannot be parsed (also a line longer than allowed).
    pub const BAD_FORMAT: u32 = 1001;
    /// A robot number or slot the controller does not serve.
    pub const BAD_ADDRESS: u32 = 1002;
    /// A move with the servo off.
    pub const SERVO_OFF: u32 = 2000;
    /// A move while another is in progress.
    pub const BUSY: u32 = 2001;
    /// A move to a position variable never set.
    pub const UNDEFINED_POSITION: u32 = 2002;
    /// An override outside 1..=100.
    pub const BAD_OVERRIDE: u32 = 2003;
    /// A target outside the arm's reach.
    pub const OUT_OF_REACH: u32 = 2004;
    /// An orientation angle outside -360..=360 deg.
    pub const BAD_ORIENTATION: u32 = 2005;
    /// More position variables than the controller holds.
    pub const TOO_MANY_POSITIONS: u32 = 2006;
    /// The request needs control of the robot, which this connection does not have.
    pub const NOT_OWNER: u32 = 3000;
    /// `CNTLON` while another connection controls the robot.
    pub const CONTROLLED_ELSEWHERE: u32 = 3001;
    /// `CNTLON` before `OPEN=`.
    pub const NOT_OPEN: u32 = 3002;
}

fn builtin_text(number: u32) -> Option<&'static str> {
    Some(match number {
        errno::UNKNOWN_COMMAND => "unknown command",
        errno::BAD_FORMAT => "the request cannot be parsed",
        errno::BAD_ADDRESS => "no such robot or slot (robot 1, slots 1 to 32)",
        errno::SERVO_OFF => "servo is off",
        errno::BUSY => "a move is in progress",
        errno::UNDEFINED_POSITION => "position variable not defined",
        errno::BAD_OVERRIDE => "override out of range (1 to 100)",
        errno::OUT_OF_REACH => "target outside the robot's reach",
        errno::BAD_ORIENTATION => "orientation out of range (-360 to 360 deg)",
        errno::TOO_MANY_POSITIONS => "too many position variables",
        errno::NOT_OWNER => "this connection does not control the robot (OPEN, then CNTLON)",
        errno::CONTROLLED_ELSEWHERE => "another connection controls the robot",
        errno::NOT_OPEN => "the session is not open (send OPEN= first)",
        _ => return None,
    })
}

/// The arm's reach: targets outside it are refused with [`errno::OUT_OF_REACH`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuLimits {
    /// Largest distance of a target from the base's vertical axis, mm.
    pub max_radius_mm: f64,
    /// Smallest distance of a target from the base's vertical axis (the arm cannot fold
    /// onto itself), mm.
    pub min_radius_mm: f64,
    /// Lowest target height above the base, mm.
    pub min_z_mm: f64,
    /// Highest target height above the base, mm.
    pub max_z_mm: f64,
}

impl Default for EmuLimits {
    /// A small six-axis arm's envelope: 900 mm reach, 100 mm dead zone at the base, from
    /// 300 mm below the base to 1000 mm above it.
    fn default() -> Self {
        Self {
            max_radius_mm: 900.0,
            min_radius_mm: 100.0,
            min_z_mm: -300.0,
            max_z_mm: 1000.0,
        }
    }
}

/// Settings of an emulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuConfig {
    /// The arm's reach.
    pub limits: EmuLimits,
    /// Longest request line accepted, bytes; a longer one is refused with
    /// [`errno::BAD_FORMAT`] and skipped up to its end.
    pub max_line_bytes: usize,
    /// Requests kept in the log ([`Emulator::commands`]), the newest.
    pub max_logged_commands: usize,
    /// Position variables a connection may hold.
    pub max_positions: usize,
    /// Connections served at once; more are accepted and closed at once.
    pub max_connections: usize,
}

impl Default for EmuConfig {
    fn default() -> Self {
        Self {
            limits: EmuLimits::default(),
            max_line_bytes: 256,
            max_logged_commands: 10_000,
            max_positions: 64,
            max_connections: 16,
        }
    }
}

/// Orientation angles are accepted within this magnitude, deg.
const MAX_ANGLE_DEG: f64 = 360.0;
/// Slots a request may address.
const SLOTS: std::ops::RangeInclusive<u32> = 1..=32;

struct Shared {
    arm: Arc<SimArm>,
    config: EmuConfig,
    faults: Mutex<Vec<Fault>>,
    commands: Mutex<VecDeque<String>>,
    texts: Mutex<BTreeMap<u32, String>>,
    last_error: Mutex<u32>,
    /// The connection that controls the robot.
    owner: Mutex<Option<u64>>,
    /// Held while a move is checked and started, so two can never start at once.
    moving: Mutex<()>,
    connections: AtomicU64,
    next_id: AtomicU64,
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
    /// Listens on `bind` (`127.0.0.1:0` for an ephemeral port) and serves `arm` with the
    /// default settings.
    ///
    /// # Errors
    /// When the socket cannot be bound.
    pub fn start(bind: &str, arm: Arc<SimArm>) -> std::io::Result<Self> {
        Self::start_with(bind, arm, EmuConfig::default())
    }

    /// Listens on `bind` and serves `arm` with `config`.
    ///
    /// # Errors
    /// When the socket cannot be bound.
    pub fn start_with(bind: &str, arm: Arc<SimArm>, config: EmuConfig) -> std::io::Result<Self> {
        let listener = TcpListener::bind(bind)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        // The simulated arm is always "connected" to its emulated controller.
        let _ = arm.connect();
        let shared = Arc::new(Shared {
            arm,
            config,
            faults: Mutex::new(Vec::new()),
            commands: Mutex::new(VecDeque::new()),
            texts: Mutex::new(BTreeMap::new()),
            last_error: Mutex::new(0),
            owner: Mutex::new(None),
            moving: Mutex::new(()),
            connections: AtomicU64::new(0),
            next_id: AtomicU64::new(1),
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

    /// The commands received (the part after `<robot>;<slot>;`), oldest first: the newest
    /// [`EmuConfig::max_logged_commands`].
    #[must_use]
    pub fn commands(&self) -> Vec<String> {
        lock(&self.shared.commands).iter().cloned().collect()
    }

    /// Whether a connection controls the robot now.
    #[must_use]
    pub fn controlled(&self) -> bool {
        lock(&self.shared.owner).is_some()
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
                let open = shared.connections.load(Ordering::SeqCst);
                if open >= shared.config.max_connections as u64 {
                    let _ = stream.shutdown(Shutdown::Both);
                    continue;
                }
                shared.connections.fetch_add(1, Ordering::SeqCst);
                let shared = Arc::clone(shared);
                std::thread::spawn(move || {
                    serve(stream, &shared);
                    shared.connections.fetch_sub(1, Ordering::SeqCst);
                });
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

/// Waits `s` seconds, watching the connection: false when the peer hangs up (a controller
/// notices its link going down even while it is busy) or the emulator shuts down.
fn wait_while_connected(stream: &TcpStream, shared: &Shared, s: f64) -> bool {
    let end = Instant::now() + Duration::from_secs_f64(s.max(0.0));
    let mut probe = [0u8; 1];
    while Instant::now() < end {
        if shared.shutdown.load(Ordering::SeqCst) {
            return false;
        }
        // The read timeout (0.1 s) paces this loop; pending bytes stay unread.
        match stream.peek(&mut probe) {
            Ok(0) => return false,
            Ok(_) => std::thread::sleep(Duration::from_millis(5).min(end - Instant::now())),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return false,
        }
    }
    true
}

/// One connection's state.
struct Session {
    id: u64,
    opened: bool,
    positions: BTreeMap<String, Pose>,
}

/// Splits the bytes received so far into complete lines, bounded: a line over `max` bytes is
/// returned as `None` (to be refused) and skipped up to its terminator.
struct LineReader {
    pending: Vec<u8>,
    max: usize,
    skipping: bool,
}

impl LineReader {
    fn push(&mut self, bytes: &[u8], out: &mut Vec<Option<String>>) {
        for &b in bytes {
            if b == b'\r' || b == b'\n' {
                if self.skipping {
                    self.skipping = false;
                } else {
                    let line = String::from_utf8_lossy(&self.pending).trim().to_owned();
                    if !line.is_empty() {
                        out.push(Some(line));
                    }
                }
                self.pending.clear();
            } else if !self.skipping {
                if self.pending.len() >= self.max {
                    self.pending.clear();
                    self.skipping = true;
                    out.push(None);
                } else {
                    self.pending.push(b);
                }
            }
        }
    }
}

fn serve(mut stream: TcpStream, shared: &Shared) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let mut session = Session {
        id: shared.next_id.fetch_add(1, Ordering::SeqCst),
        opened: false,
        positions: BTreeMap::new(),
    };
    let mut reader = LineReader {
        pending: Vec::new(),
        max: shared.config.max_line_bytes,
        skipping: false,
    };
    let mut buf = [0u8; 512];
    'conn: while !shared.shutdown.load(Ordering::SeqCst) {
        let n = match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => break,
        };
        let mut lines = Vec::new();
        reader.push(&buf[..n], &mut lines);
        for line in lines {
            match answer(shared, &mut session, line) {
                Answer::Reply(reply) => {
                    if stream.write_all(format!("{reply}\r").as_bytes()).is_err() {
                        break 'conn;
                    }
                }
                Answer::ReplyAndClose { reply, after_s } => {
                    let _ = stream.write_all(format!("{reply}\r").as_bytes());
                    sleep_unless_shutdown(shared, after_s);
                    break 'conn;
                }
                Answer::Stall {
                    for_s,
                    line,
                    command,
                } => {
                    if !wait_while_connected(&stream, shared, for_s) {
                        break 'conn;
                    }
                    let reply = handle(shared, &mut session, &line, &command);
                    if stream.write_all(format!("{reply}\r").as_bytes()).is_err() {
                        break 'conn;
                    }
                }
            }
        }
    }
    let _ = stream.shutdown(Shutdown::Both);
    // Only the owner's link going down stops the robot, as a controller's external-control
    // link does; another client hanging up changes nothing.
    if release_control(shared, session.id) && shared.arm.is_moving() {
        let _ = shared.arm.stop();
    }
}

/// Gives up control if `id` has it; whether it had.
fn release_control(shared: &Shared, id: u64) -> bool {
    let mut owner = lock(&shared.owner);
    if *owner == Some(id) {
        *owner = None;
        true
    } else {
        false
    }
}

/// What to send back for a request.
enum Answer {
    /// The reply.
    Reply(String),
    /// The reply, then the connection closes after `after_s` seconds.
    ReplyAndClose { reply: String, after_s: f64 },
    /// An injected stall: wait `for_s` seconds, then handle the request (unless the peer
    /// hangs up or the emulator shuts down meanwhile).
    Stall {
        for_s: f64,
        line: String,
        command: String,
    },
}

/// Logs the request, applies an injected fault if one matches, and answers it.
fn answer(shared: &Shared, session: &mut Session, line: Option<String>) -> Answer {
    let Some(line) = line else {
        return Answer::Reply(refuse(shared, errno::BAD_FORMAT));
    };
    let command = line.splitn(3, ';').nth(2).unwrap_or("").to_owned();
    {
        let mut log = lock(&shared.commands);
        if log.len() >= shared.config.max_logged_commands.max(1) {
            log.pop_front();
        }
        log.push_back(command.clone());
    }
    let fault = {
        let mut faults = lock(&shared.faults);
        faults
            .iter()
            .position(|f| command.starts_with(&f.command))
            .map(|i| faults.remove(i))
    };
    match fault.map(|f| f.action) {
        Some(FaultAction::Error { number, text }) => {
            lock(&shared.texts).insert(number, text);
            Answer::Reply(refuse(shared, number))
        }
        Some(FaultAction::Stall { for_s }) => Answer::Stall {
            for_s,
            line,
            command,
        },
        Some(FaultAction::Drop { after_s }) => Answer::ReplyAndClose {
            reply: handle(shared, session, &line, &command),
            after_s,
        },
        None => {
            let reply = handle(shared, session, &line, &command);
            if command == "CLOSE" {
                Answer::ReplyAndClose {
                    reply,
                    after_s: 0.0,
                }
            } else {
                Answer::Reply(reply)
            }
        }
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

/// Whether the request's robot number and slot are served: robot 1, slots 1 to 32.
fn address_ok(line: &str) -> bool {
    let mut parts = line.splitn(3, ';');
    let (Some(robot), Some(slot)) = (parts.next(), parts.next()) else {
        return false;
    };
    robot.trim() == "1" && slot.trim().parse::<u32>().is_ok_and(|s| SLOTS.contains(&s))
}

/// Commands any connection may send, owner or not.
fn read_only(command: &str) -> bool {
    matches!(command, "STATE" | "PPOSF" | "CLOSE" | "STOP")
        || command.starts_with("OPEN=")
        || command.starts_with("ERRORMES")
}

fn handle(shared: &Shared, session: &mut Session, line: &str, command: &str) -> String {
    if line.splitn(3, ';').count() < 3 {
        return refuse(shared, errno::BAD_FORMAT);
    }
    if !address_ok(line) {
        return refuse(shared, errno::BAD_ADDRESS);
    }
    if read_only(command) {
        return handle_read_only(shared, session, command);
    }
    if command == "CNTLON" {
        return take_control(shared, session);
    }
    if *lock(&shared.owner) != Some(session.id) {
        return refuse(shared, errno::NOT_OWNER);
    }
    handle_control(shared, session, command)
}

/// `CNTLON`: the connection takes control, if it opened the session and nobody else has it.
fn take_control(shared: &Shared, session: &Session) -> String {
    if !session.opened {
        return refuse(shared, errno::NOT_OPEN);
    }
    let mut owner = lock(&shared.owner);
    match *owner {
        Some(id) if id != session.id => refuse(shared, errno::CONTROLLED_ELSEWHERE),
        _ => {
            *owner = Some(session.id);
            "QoK".to_owned()
        }
    }
}

/// The requests any connection may send.
fn handle_read_only(shared: &Shared, session: &mut Session, command: &str) -> String {
    let arm = &shared.arm;
    let ok = "QoK".to_owned();
    match command {
        // A teach pendant's stop: accepted from anyone.
        "STOP" => {
            let _ = arm.stop();
            ok
        }
        "CLOSE" => {
            release_control(shared, session.id);
            ok
        }
        "PPOSF" => {
            let p = arm.pose();
            format!(
                "QoKX;{:.2};Y;{:.2};Z;{:.2};A;{:.2};B;{:.2};C;{:.2};L1;0.00;;7,0;100;0.00;00000000",
                p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg
            )
        }
        "STATE" => {
            let st = arm.state().unwrap_or_default();
            format!(
                "QoKSRV={};MOV={};OVRD={};HND={};ERR={}",
                u8::from(st.servo_on),
                u8::from(st.moving),
                st.override_percent.round(),
                u8::from(st.gripper == Gripper::Closed),
                *lock(&shared.last_error)
            )
        }
        _ if command.starts_with("OPEN=") => {
            session.opened = true;
            ok
        }
        _ => {
            let Some(Ok(n)) = command
                .strip_prefix("ERRORMES")
                .map(|n| n.trim().parse::<u32>())
            else {
                return refuse(shared, errno::BAD_FORMAT);
            };
            let text = lock(&shared.texts)
                .get(&n)
                .cloned()
                .or_else(|| builtin_text(n).map(str::to_owned))
                .unwrap_or_default();
            format!("QoK{text}")
        }
    }
}

/// The requests only the owner may send.
fn handle_control(shared: &Shared, session: &mut Session, command: &str) -> String {
    let arm = &shared.arm;
    let ok = "QoK".to_owned();
    match command {
        "CNTLOFF" => {
            release_control(shared, session.id);
            return ok;
        }
        "SRVON" | "SRVOFF" => {
            let _ = arm.set_servo(command == "SRVON");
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
        _ => {}
    }
    if let Some(v) = command.strip_prefix("OVRD=") {
        return match v.trim().parse::<f64>() {
            Ok(p) if (1.0..=100.0).contains(&p) && arm.set_override(p).is_ok() => ok,
            _ => refuse(shared, errno::BAD_OVERRIDE),
        };
    }
    if let Some(rest) = command.strip_prefix("EXEC") {
        if let Some((name, value)) = rest.split_once('=') {
            return set_position(shared, session, name.trim(), value);
        }
        return start_move(shared, session, rest);
    }
    refuse(shared, errno::UNKNOWN_COMMAND)
}

/// Why a target cannot be reached, as the controller's error number.
fn reach_error(limits: &EmuLimits, p: &Pose) -> Option<u32> {
    let radius = p.x_mm.hypot(p.y_mm);
    if !(limits.min_radius_mm..=limits.max_radius_mm).contains(&radius)
        || !(limits.min_z_mm..=limits.max_z_mm).contains(&p.z_mm)
    {
        return Some(errno::OUT_OF_REACH);
    }
    [p.a_deg, p.b_deg, p.c_deg]
        .iter()
        .any(|a| a.abs() > MAX_ANGLE_DEG)
        .then_some(errno::BAD_ORIENTATION)
}

/// `EXECP<n>=(x,y,z,a,b,c)(fl1,fl2)`: sets a position variable of the session, refusing a
/// target the arm cannot reach.
fn set_position(shared: &Shared, session: &mut Session, name: &str, value: &str) -> String {
    if !name.starts_with('P') || name.len() > 8 || !name[1..].chars().all(|c| c.is_ascii_digit()) {
        return refuse(shared, errno::UNKNOWN_COMMAND);
    }
    let Some(pose) = parse_position(value) else {
        return refuse(shared, errno::BAD_FORMAT);
    };
    if let Some(e) = reach_error(&shared.config.limits, &pose) {
        return refuse(shared, e);
    }
    if !session.positions.contains_key(name)
        && session.positions.len() >= shared.config.max_positions
    {
        return refuse(shared, errno::TOO_MANY_POSITIONS);
    }
    session.positions.insert(name.to_owned(), pose);
    "QoK".to_owned()
}

/// `EXECMVS P<n>` / `EXECMOV P<n>`: starts a linear or joint move; acknowledged once the
/// motion has started, so that `STATE` shows it moving.
fn start_move(shared: &Shared, session: &Session, rest: &str) -> String {
    let (linear, var) = if let Some(v) = rest.strip_prefix("MVS ") {
        (true, v)
    } else if let Some(v) = rest.strip_prefix("MOV ") {
        (false, v)
    } else {
        return refuse(shared, errno::UNKNOWN_COMMAND);
    };
    let Some(target) = session.positions.get(var.trim()).copied() else {
        return refuse(shared, errno::UNDEFINED_POSITION);
    };
    let _starting = lock(&shared.moving);
    let st = shared.arm.state().unwrap_or_default();
    if !st.servo_on {
        return refuse(shared, errno::SERVO_OFF);
    }
    if st.moving {
        return refuse(shared, errno::BUSY);
    }
    *lock(&shared.last_error) = 0;
    let arm = Arc::clone(&shared.arm);
    std::thread::spawn(move || {
        // The outcome is visible through STATE and PPOSF.
        let _ = if linear {
            arm.move_linear(&target)
        } else {
            arm.move_joint(&target)
        };
    });
    let t0 = Instant::now();
    while !shared.arm.is_moving()
        && shared.arm.pose() != target
        && t0.elapsed() < Duration::from_millis(200)
    {
        std::thread::sleep(Duration::from_micros(200));
    }
    "QoK".to_owned()
}
