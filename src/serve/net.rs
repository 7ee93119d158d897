//! The server's sockets: a listener, one thread per client (at most [`MAX_CLIENTS`]), one
//! controlling client at a time, bounded lines, a request rate limit and an idle timeout.

use super::protocol::{
    BAD_TOKEN, MAX_LINE_BYTES, NOT_CONTROLLER, Refusal, Request, TOO_LONG, TOO_MANY,
};
use super::session::Session;
use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Most clients connected at once; one more is told so and closed.
pub const MAX_CLIENTS: usize = 4;
/// Most requests a client may send per second; beyond it each gets [`TOO_MANY`].
pub const MAX_REQUESTS_PER_S: u32 = 50;
/// A client silent this long is disconnected (a robot program polls far more often).
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(600);

/// What the server shares between its client threads.
struct Shared {
    session: Mutex<Session>,
    /// The controlling client's number.
    controller: Mutex<Option<u64>>,
    token: Option<String>,
    clients: AtomicUsize,
    stop: AtomicBool,
    log: Box<dyn Fn(&str) + Send + Sync>,
}

/// A running server.
pub struct Server {
    shared: Arc<Shared>,
    addr: SocketAddr,
    accept: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Listens on `bind` and serves `session`; `token`, when given, is what `CONTROL` must
    /// carry; `log` gets one line per connection and per refusal.
    ///
    /// # Errors
    /// The operating system's error when `bind` cannot be listened on.
    pub fn start(
        bind: &str,
        session: Session,
        token: Option<String>,
        log: impl Fn(&str) + Send + Sync + 'static,
    ) -> std::io::Result<Self> {
        let listener = TcpListener::bind(bind)?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            session: Mutex::new(session),
            controller: Mutex::new(None),
            token,
            clients: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            log: Box::new(log),
        });
        listener.set_nonblocking(true)?;
        let s = Arc::clone(&shared);
        let accept = std::thread::Builder::new()
            .name("coilpick-serve".to_owned())
            .spawn(move || accept_loop(&listener, &s))?;
        Ok(Self {
            shared,
            addr,
            accept: Some(accept),
        })
    }

    /// The address it listens on.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Blocks until the server stops (it does not by itself: the process is ended).
    pub fn wait(mut self) {
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    let mut next_client = 1u64;
    while !shared.stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                let n = next_client;
                next_client += 1;
                if shared.clients.load(Ordering::SeqCst) >= MAX_CLIENTS {
                    let mut s = stream;
                    let _ = s.write_all(
                        format!("{}\r\n", Refusal::new(TOO_MANY, "too many clients").line())
                            .as_bytes(),
                    );
                    (shared.log)(&format!("client {n} ({peer}): refused, too many clients"));
                    continue;
                }
                shared.clients.fetch_add(1, Ordering::SeqCst);
                let s = Arc::clone(shared);
                let spawned = std::thread::Builder::new()
                    .name(format!("coilpick-serve-{n}"))
                    .spawn(move || {
                        (s.log)(&format!("client {n} ({peer}): connected"));
                        let why = serve_client(stream, n, &s);
                        release(&s, n);
                        s.clients.fetch_sub(1, Ordering::SeqCst);
                        (s.log)(&format!("client {n} ({peer}): gone ({why})"));
                    });
                if spawned.is_err() {
                    shared.clients.fetch_sub(1, Ordering::SeqCst);
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// Gives control up if client `n` has it (it left).
fn release(shared: &Shared, n: u64) {
    let mut c = lock(&shared.controller);
    if *c == Some(n) {
        *c = None;
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Serves one client until it quits, goes silent or breaks the connection; why it ended.
fn serve_client(stream: TcpStream, n: u64, shared: &Shared) -> String {
    if stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .is_err()
    {
        return "socket set-up failed".to_owned();
    }
    let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
    let Ok(writer) = stream.try_clone() else {
        return "socket set-up failed".to_owned();
    };
    let mut writer = writer;
    let mut reader = BufReader::new(stream);
    let mut line = Vec::with_capacity(MAX_LINE_BYTES);
    let mut last_heard = Instant::now();
    let mut window = (Instant::now(), 0u32);
    loop {
        if shared.stop.load(Ordering::SeqCst) {
            return "server stopped".to_owned();
        }
        match read_line(&mut reader, &mut line) {
            Ok(LineRead::Line) => {}
            Ok(LineRead::Pending) => {
                if last_heard.elapsed() > IDLE_TIMEOUT {
                    return "idle".to_owned();
                }
                continue;
            }
            Ok(LineRead::TooLong) => {
                let _ = send(&mut writer, &too_long().line());
                return "line too long".to_owned();
            }
            Ok(LineRead::Closed) => return "closed".to_owned(),
            Err(e) => return e.to_string(),
        }
        last_heard = Instant::now();
        let text = String::from_utf8_lossy(&line).trim().to_owned();
        line.clear();
        if text.is_empty() {
            continue;
        }
        if window.0.elapsed() >= Duration::from_secs(1) {
            window = (Instant::now(), 0);
        }
        window.1 += 1;
        let (reply, quit) = if window.1 > MAX_REQUESTS_PER_S {
            (
                Refusal::new(TOO_MANY, "too many requests: at most 50 a second").line(),
                false,
            )
        } else {
            handle(&text, n, shared)
        };
        if send(&mut writer, &reply).is_err() {
            return "write failed".to_owned();
        }
        if quit {
            return "quit".to_owned();
        }
    }
}

fn too_long() -> Refusal {
    Refusal::new(
        TOO_LONG,
        format!("request longer than {MAX_LINE_BYTES} bytes; closing"),
    )
}

fn send(writer: &mut TcpStream, reply: &str) -> std::io::Result<()> {
    writer.write_all(reply.as_bytes())?;
    writer.write_all(b"\r\n")?;
    writer.flush()
}

/// What reading a line gave.
enum LineRead {
    /// A whole line is in the buffer.
    Line,
    /// Nothing more yet (read timeout): the caller checks its clocks and reads on.
    Pending,
    /// The line passed [`MAX_LINE_BYTES`].
    TooLong,
    /// The client closed the connection.
    Closed,
}

/// Reads until LF or CR into `line` (kept across calls while the line is incomplete), at most
/// [`MAX_LINE_BYTES`].
fn read_line(reader: &mut BufReader<TcpStream>, line: &mut Vec<u8>) -> std::io::Result<LineRead> {
    loop {
        let chunk = match reader.fill_buf() {
            Ok([]) => return Ok(LineRead::Closed),
            Ok(c) => c,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return Ok(LineRead::Pending);
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        let end = chunk.iter().position(|&b| b == b'\n' || b == b'\r');
        let take = end.map_or(chunk.len(), |i| i + 1);
        line.extend_from_slice(&chunk[..take]);
        reader.consume(take);
        if line.len() > MAX_LINE_BYTES + 1 {
            return Ok(LineRead::TooLong);
        }
        if end.is_some() {
            return Ok(LineRead::Line);
        }
    }
}

/// The reply to one request line of client `n`, and whether the client quits.
fn handle(text: &str, n: u64, shared: &Shared) -> (String, bool) {
    let request = match Request::parse(text) {
        Ok(r) => r,
        Err(e) => return (e.line(), false),
    };
    match &request {
        Request::Control { token } => return (take_control(shared, n, token.as_deref()), false),
        Request::Release => {
            release(shared, n);
            return ("OK released".to_owned(), false);
        }
        Request::Quit => return ("OK bye".to_owned(), true),
        _ => {}
    }
    if !request.read_only() && *lock(&shared.controller) != Some(n) {
        let e = Refusal::new(
            NOT_CONTROLLER,
            "send CONTROL first: only the controlling client may",
        );
        return (e.line(), false);
    }
    let reply = lock(&shared.session)
        .answer(&request)
        .unwrap_or_else(|e| e.line());
    (reply, false)
}

/// `CONTROL`: client `n` takes control if nobody has it and its token is right.
fn take_control(shared: &Shared, n: u64, token: Option<&str>) -> String {
    if let Some(want) = &shared.token
        && token != Some(want.as_str())
    {
        return Refusal::new(BAD_TOKEN, "wrong or missing token").line();
    }
    let mut c = lock(&shared.controller);
    match *c {
        Some(other) if other != n => {
            Refusal::new(NOT_CONTROLLER, "another client has control").line()
        }
        _ => {
            *c = Some(n);
            "OK control".to_owned()
        }
    }
}
