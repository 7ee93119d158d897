//! A client of the Mitsubishi MELFA Ethernet "R3" text protocol over TCP (default port 10001).
//! The exact framing, the requests sent and the replies understood are in `docs/formats.md`
//! ("MELFA R3 protocol"). It was written from the protocol as specified for this project and
//! tested against `robot::emu` only, not against a real controller.
//!
//! In short: each request is one line `<robot>;<slot>;<COMMAND>` terminated by CR; each reply
//! is one CR-terminated line starting `QoK` (accepted, data follows) or `QeR<errno>` (refused;
//! the client then asks `ERRORMES<errno>` for the text). Moves are asynchronous on the
//! controller (`EXECMVS` is acknowledged at once); the client polls `STATE` until the motion
//! ends, then reads `PPOSF` to see whether the target was reached.
//!
//! Threading: the connection lives behind a mutex held for one request/reply round trip only.
//! [`Driver::stop`] first raises a flag that a moving thread checks before each of its polls
//! (so the mover sends nothing more), then sends `STOP` as soon as the round trip in flight,
//! if any, ends (at most the read timeout).

use super::{Driver, Gripper, Pose, RobotError, RobotState};
use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where the controller is and how long to wait for it.
#[derive(Debug, Clone, PartialEq)]
pub struct MelfaConfig {
    /// `host:port` of the controller (R3 default port 10001).
    pub addr: String,
    /// Robot number, the first field of every request (1 for a single arm).
    pub robot: u32,
    /// Time allowed for the TCP connection, seconds.
    pub connect_timeout_s: f64,
    /// Time allowed for each reply, seconds; on expiry the connection is closed.
    pub read_timeout_s: f64,
    /// Time allowed for a whole move, seconds.
    pub move_timeout_s: f64,
    /// Interval between two `STATE` polls during a move, seconds.
    pub poll_interval_s: f64,
    /// A move counts as reached when the final position is this close, millimetres.
    pub reach_tolerance_mm: f64,
    /// The home pose of [`Driver::home`].
    pub home: Pose,
}

impl Default for MelfaConfig {
    fn default() -> Self {
        Self {
            addr: "192.168.0.20:10001".to_owned(),
            robot: 1,
            connect_timeout_s: 3.0,
            read_timeout_s: 2.0,
            move_timeout_s: 60.0,
            poll_interval_s: 0.02,
            reach_tolerance_mm: 0.05,
            home: Pose::new(400.0, 0.0, 400.0, 180.0, 0.0, 180.0),
        }
    }
}

/// The slot of control requests.
const SLOT_CONTROL: u32 = 1;
/// The slot of `EXEC` requests (program execution).
const SLOT_EXEC: u32 = 9;
/// The longest reply line read, bytes (a `PPOSF` reply is about 100).
const MAX_REPLY_BYTES: usize = 4096;

struct Conn {
    writer: TcpStream,
    reader: BufReader<TcpStream>,
}

/// The R3 client. Shared between threads as `Arc<MelfaClient>`.
pub struct MelfaClient {
    config: MelfaConfig,
    conn: Mutex<Option<Conn>>,
    stop_requested: AtomicBool,
}

/// Fields of a `STATE` reply (see `docs/formats.md`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Status {
    servo_on: bool,
    moving: bool,
    override_percent: f64,
    hand_closed: bool,
    error: u32,
}

impl MelfaClient {
    /// A client for `config`; nothing is sent before [`Driver::connect`].
    #[must_use]
    pub fn new(config: MelfaConfig) -> Self {
        Self {
            config,
            conn: Mutex::new(None),
            stop_requested: AtomicBool::new(false),
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &MelfaConfig {
        &self.config
    }

    /// Whether a connection is open (it is closed after a timeout or a drop).
    #[must_use]
    pub fn is_connected(&self) -> bool {
        self.lock().is_some()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Option<Conn>> {
        self.conn
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Sends one request and returns the data after `QoK`. On `QeR<n>` asks `ERRORMES<n>` and
    /// returns [`RobotError::Controller`]. On a timeout or a broken connection the
    /// connection is closed.
    ///
    /// # Errors
    /// [`RobotError::NotConnected`], [`RobotError::Timeout`], [`RobotError::ConnectionDropped`],
    /// [`RobotError::Controller`], [`RobotError::Protocol`].
    pub fn request(&self, slot: u32, command: &str) -> Result<String, RobotError> {
        let mut guard = self.lock();
        let Some(conn) = guard.as_mut() else {
            return Err(RobotError::NotConnected);
        };
        let reply = match self.round_trip(conn, slot, command) {
            Ok(r) => r,
            Err(e) => {
                *guard = None;
                return Err(e);
            }
        };
        if let Some(data) = reply.strip_prefix("QoK") {
            return Ok(data.to_owned());
        }
        if let Some(rest) = reply.strip_prefix("QeR") {
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            let Ok(number) = digits.parse::<u32>() else {
                return Err(RobotError::Protocol {
                    command: command.to_owned(),
                    reply,
                });
            };
            let text = match self.round_trip(conn, SLOT_CONTROL, &format!("ERRORMES{number}")) {
                Ok(r) => match r.strip_prefix("QoK") {
                    Some(t) if !t.trim().is_empty() => t.trim().to_owned(),
                    _ => format!("(no text: ERRORMES replied `{r}`)"),
                },
                Err(e) => {
                    *guard = None;
                    format!("(no text: {e})")
                }
            };
            return Err(RobotError::Controller {
                command: command.to_owned(),
                number,
                text,
            });
        }
        Err(RobotError::Protocol {
            command: command.to_owned(),
            reply,
        })
    }

    fn round_trip(&self, conn: &mut Conn, slot: u32, command: &str) -> Result<String, RobotError> {
        let line = format!("{};{slot};{command}\r", self.config.robot);
        let dropped = |e: &std::io::Error| RobotError::ConnectionDropped {
            command: command.to_owned(),
            message: e.to_string(),
        };
        conn.writer
            .write_all(line.as_bytes())
            .and_then(|()| conn.writer.flush())
            .map_err(|e| dropped(&e))?;
        self.read_reply(conn, command)
    }

    /// Reads one CR-terminated reply within the read timeout in all (not per read: a peer
    /// that trickles bytes must not hold the request longer) and at most [`MAX_REPLY_BYTES`]
    /// long (a peer that never sends CR must not fill memory).
    fn read_reply(&self, conn: &mut Conn, command: &str) -> Result<String, RobotError> {
        let timeout = Duration::from_secs_f64(self.config.read_timeout_s.max(0.001));
        let deadline = Instant::now() + timeout;
        let timed_out = || RobotError::Timeout {
            command: command.to_owned(),
            timeout_s: self.config.read_timeout_s,
        };
        let dropped = |message: String| RobotError::ConnectionDropped {
            command: command.to_owned(),
            message,
        };
        let mut buf: Vec<u8> = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(timed_out());
            }
            conn.reader
                .get_ref()
                .set_read_timeout(Some(left))
                .map_err(|e| dropped(e.to_string()))?;
            let chunk = match conn.reader.fill_buf() {
                Ok([]) => return Err(dropped("closed by the controller".to_owned())),
                Ok(chunk) => chunk,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Err(timed_out());
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(dropped(e.to_string())),
            };
            let (taken, ended) = match chunk.iter().position(|&b| b == b'\r') {
                Some(i) => (i + 1, true),
                None => (chunk.len(), false),
            };
            buf.extend_from_slice(&chunk[..taken]);
            conn.reader.consume(taken);
            if buf.len() > MAX_REPLY_BYTES {
                return Err(RobotError::Protocol {
                    command: command.to_owned(),
                    reply: format!(
                        "a reply longer than {MAX_REPLY_BYTES} bytes without an end of line"
                    ),
                });
            }
            if ended {
                let text = String::from_utf8_lossy(&buf).trim().to_owned();
                if !text.is_empty() {
                    return Ok(text);
                }
                buf.clear(); // a stray LF or an empty line
            }
        }
    }

    fn status(&self) -> Result<Status, RobotError> {
        let data = self.request(SLOT_CONTROL, "STATE")?;
        parse_state(&data).ok_or_else(|| RobotError::Protocol {
            command: "STATE".to_owned(),
            reply: format!("QoK{data}"),
        })
    }

    fn position(&self) -> Result<Pose, RobotError> {
        let data = self.request(SLOT_CONTROL, "PPOSF")?;
        parse_pposf(&data).ok_or_else(|| RobotError::Protocol {
            command: "PPOSF".to_owned(),
            reply: format!("QoK{data}"),
        })
    }

    fn run_move(&self, target: &Pose, linear: bool) -> Result<(), RobotError> {
        self.stop_requested.store(false, Ordering::SeqCst);
        let p = target;
        self.request(
            SLOT_EXEC,
            &format!(
                "EXECP1=({:.3},{:.3},{:.3},{:.3},{:.3},{:.3})(7,0)",
                p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg
            ),
        )?;
        if self.stop_requested.load(Ordering::SeqCst) {
            return Err(RobotError::Stopped { target: *target });
        }
        let exec = if linear { "EXECMVS P1" } else { "EXECMOV P1" };
        self.request(SLOT_EXEC, exec)?;
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.move_timeout_s);
        let poll = Duration::from_secs_f64(self.config.poll_interval_s.max(0.001));
        loop {
            if self.stop_requested.load(Ordering::SeqCst) {
                return Err(RobotError::Stopped { target: *target });
            }
            if Instant::now() > deadline {
                // Do not leave an arm moving that we no longer watch.
                let _ = self.request(SLOT_CONTROL, "STOP");
                return Err(RobotError::Timeout {
                    command: exec.to_owned(),
                    timeout_s: self.config.move_timeout_s,
                });
            }
            if !self.status()?.moving {
                break;
            }
            std::thread::sleep(poll);
        }
        let reached = self.position()?;
        // Written so that a position that is not a number counts as not reached.
        let close = reached.distance_mm(target) <= self.config.reach_tolerance_mm
            && reached.rotation_deg(target) <= 0.01;
        if !close {
            return Err(RobotError::Stopped { target: *target });
        }
        Ok(())
    }
}

/// Parses the data of a `STATE` reply: `key=value` fields separated by `;`.
fn parse_state(data: &str) -> Option<Status> {
    let mut s = Status::default();
    let mut seen = 0;
    for field in data.split(';') {
        let Some((key, value)) = field.split_once('=') else {
            continue;
        };
        let value = value.trim();
        match key.trim() {
            "SRV" => s.servo_on = value == "1",
            "MOV" => s.moving = value == "1",
            "OVRD" => s.override_percent = value.parse().ok()?,
            "HND" => s.hand_closed = value == "1",
            "ERR" => s.error = value.parse().ok()?,
            _ => continue,
        }
        seen += 1;
    }
    (seen == 5).then_some(s)
}

/// Parses the data of a `PPOSF` reply: `X;x;Y;y;Z;z;A;a;B;b;C;c;...` (further fields ignored).
fn parse_pposf(data: &str) -> Option<Pose> {
    let tokens: Vec<&str> = data.split(';').map(str::trim).collect();
    let mut v = [f64::NAN; 6];
    for (i, name) in ["X", "Y", "Z", "A", "B", "C"].iter().enumerate() {
        let k = tokens.iter().position(|t| t == name)?;
        v[i] = tokens
            .get(k + 1)?
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())?;
    }
    Some(Pose::from_array(v))
}

impl Driver for MelfaClient {
    fn name(&self) -> String {
        format!("melfa {}", self.config.addr)
    }

    fn connect(&self) -> Result<(), RobotError> {
        let refused = |message: String| RobotError::ConnectionRefused {
            addr: self.config.addr.clone(),
            message,
        };
        let addrs: Vec<_> = self
            .config
            .addr
            .to_socket_addrs()
            .map_err(|e| refused(e.to_string()))?
            .collect();
        let timeout = Duration::from_secs_f64(self.config.connect_timeout_s.max(0.001));
        let mut last = "no address".to_owned();
        let mut stream = None;
        for a in &addrs {
            match TcpStream::connect_timeout(a, timeout) {
                Ok(s) => {
                    stream = Some(s);
                    break;
                }
                Err(e) => last = e.to_string(),
            }
        }
        let Some(stream) = stream else {
            return Err(refused(last));
        };
        let read_timeout = Duration::from_secs_f64(self.config.read_timeout_s.max(0.001));
        let setup = (|| {
            stream.set_nodelay(true)?;
            stream.set_read_timeout(Some(read_timeout))?;
            stream.set_write_timeout(Some(read_timeout))?;
            let reader = BufReader::new(stream.try_clone()?);
            Ok::<_, std::io::Error>(Conn {
                writer: stream,
                reader,
            })
        })();
        let conn = setup.map_err(|e| refused(e.to_string()))?;
        *self.lock() = Some(conn);
        self.request(SLOT_CONTROL, "OPEN=NARCUSR")?;
        self.request(SLOT_CONTROL, "CNTLON")?;
        Ok(())
    }

    fn disconnect(&self) -> Result<(), RobotError> {
        if !self.is_connected() {
            return Ok(());
        }
        let off = self.request(SLOT_CONTROL, "CNTLOFF");
        let close = self.request(SLOT_CONTROL, "CLOSE");
        *self.lock() = None;
        off.and(close).map(|_| ())
    }

    fn state(&self) -> Result<RobotState, RobotError> {
        let status = self.status()?;
        let pose = self.position()?;
        let error = if status.error == 0 {
            None
        } else {
            let text = self
                .request(SLOT_CONTROL, &format!("ERRORMES{}", status.error))
                .unwrap_or_else(|e| format!("(no text: {e})"));
            Some(format!("{}: {}", status.error, text.trim()))
        };
        Ok(RobotState {
            pose,
            gripper: if status.hand_closed {
                Gripper::Closed
            } else {
                Gripper::Open
            },
            servo_on: status.servo_on,
            moving: status.moving,
            override_percent: status.override_percent,
            error,
        })
    }

    fn set_servo(&self, on: bool) -> Result<(), RobotError> {
        self.request(SLOT_CONTROL, if on { "SRVON" } else { "SRVOFF" })
            .map(|_| ())
    }

    fn set_override(&self, percent: f64) -> Result<(), RobotError> {
        if !(percent.is_finite() && percent > 0.0 && percent <= 100.0) {
            return Err(RobotError::NotReady(format!(
                "override {percent} % is outside (0, 100]"
            )));
        }
        self.request(SLOT_CONTROL, &format!("OVRD={}", percent.round()))
            .map(|_| ())
    }

    fn move_joint(&self, target: &Pose) -> Result<(), RobotError> {
        self.run_move(target, false)
    }

    fn move_linear(&self, target: &Pose) -> Result<(), RobotError> {
        self.run_move(target, true)
    }

    fn set_gripper(&self, gripper: Gripper) -> Result<(), RobotError> {
        let command = match gripper {
            Gripper::Closed => "HNDON1",
            Gripper::Open => "HNDOFF1",
        };
        self.request(SLOT_CONTROL, command).map(|_| ())
    }

    fn home(&self) -> Result<(), RobotError> {
        self.run_move(&self.config.home, false)
    }

    fn home_pose(&self) -> Pose {
        self.config.home
    }

    fn stop(&self) -> Result<(), RobotError> {
        self.stop_requested.store(true, Ordering::SeqCst);
        self.request(SLOT_CONTROL, "STOP").map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_state_and_position() {
        let s = parse_state("SRV=1;MOV=0;OVRD=25;HND=1;ERR=0").unwrap();
        assert!(s.servo_on && !s.moving && s.hand_closed);
        assert_eq!(s.override_percent, 25.0);
        assert!(parse_state("SRV=1;MOV=0").is_none());
        let p = parse_pposf(
            "X;400.00;Y;-12.50;Z;300.00;A;180.00;B;0.00;C;90.00;L1;0.00;;7,0;100;0.00;00000000",
        )
        .unwrap();
        assert_eq!(p, Pose::new(400.0, -12.5, 300.0, 180.0, 0.0, 90.0));
        assert!(parse_pposf("X;1;Y;2").is_none());
        // A position that is not a number is no position (a move would count as reached).
        assert!(parse_pposf("X;NaN;Y;0;Z;0;A;0;B;0;C;0").is_none());
        assert!(parse_pposf("X;0;Y;inf;Z;0;A;0;B;0;C;0").is_none());
    }

    /// A stand-in controller on loopback that accepts `OPEN` and `CNTLON`, then answers the
    /// next request with `reply` (called with the stream until it returns false).
    fn stand_in(
        reply: impl FnOnce(&mut TcpStream) + Send + 'static,
    ) -> (String, std::thread::JoinHandle<()>) {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap().to_string();
        let handle = std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut line = Vec::new();
            for _ in 0..3 {
                line.clear();
                reader.read_until(b'\r', &mut line).unwrap();
                if line.ends_with(b"OPEN=NARCUSR\r") || line.ends_with(b"CNTLON\r") {
                    stream.write_all(b"QoK\r").unwrap();
                }
            }
            reply(&mut stream);
        });
        (addr, handle)
    }

    #[test]
    fn a_reply_that_never_ends_is_cut_off_in_time_and_in_size() {
        // Bytes without an end of line, a chunk every 20 ms for 3 s.
        let (addr, peer) = stand_in(|stream| {
            let chunk = vec![b'A'; 1 << 20];
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(3) {
                if stream.write_all(&chunk).is_err() {
                    return; // the client hung up, as it should
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        let client = MelfaClient::new(MelfaConfig {
            addr,
            read_timeout_s: 0.3,
            ..MelfaConfig::default()
        });
        client.connect().unwrap();
        let start = Instant::now();
        let e = client.state().unwrap_err();
        assert!(
            start.elapsed() < Duration::from_secs(1),
            "{:?}",
            start.elapsed()
        );
        assert!(
            matches!(e, RobotError::Protocol { .. } | RobotError::Timeout { .. }),
            "{e}"
        );
        assert!(!client.is_connected());
        peer.join().unwrap();
    }

    #[test]
    fn a_reply_trickled_a_byte_at_a_time_times_out_in_all() {
        let (addr, peer) = stand_in(|stream| {
            for _ in 0..40 {
                if stream.write_all(b"Q").is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        let client = MelfaClient::new(MelfaConfig {
            addr,
            read_timeout_s: 0.3,
            ..MelfaConfig::default()
        });
        client.connect().unwrap();
        let start = Instant::now();
        let e = client.state().unwrap_err();
        let took = start.elapsed();
        assert!(matches!(e, RobotError::Timeout { .. }), "{e}");
        assert!(took < Duration::from_millis(800), "{took:?}");
        peer.join().unwrap();
    }

    #[test]
    fn connection_refused_is_clear() {
        // Bind then drop a listener: its port is very likely closed now.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let client = MelfaClient::new(MelfaConfig {
            addr: format!("127.0.0.1:{port}"),
            connect_timeout_s: 0.5,
            ..MelfaConfig::default()
        });
        let e = client.connect().unwrap_err();
        assert!(matches!(e, RobotError::ConnectionRefused { .. }), "{e}");
        assert!(e.to_string().contains("cannot connect"), "{e}");
        assert_eq!(client.state().unwrap_err(), RobotError::NotConnected);
    }
}
