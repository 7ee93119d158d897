//! The MELFA R3 protocol over loopback: the emulator's request parser and the client's reply
//! parser, on edited and random lines.

use crate::{assert_memory_bounded, config, number_text, within, yaml_number_spans};
use coilpick::robot::emu::Emulator;
use coilpick::robot::melfa::{MelfaClient, MelfaConfig};
use coilpick::robot::sim::{SimArm, SimArmConfig};
use coilpick::robot::{Driver, Pose};
use proptest::prelude::*;
use proptest::sample::Index;
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, LazyLock};
use std::time::{Duration, Instant};

/// Requests of a normal session, in order.
const SESSION: &[&str] = &[
    "1;1;OPEN=NARCUSR",
    "1;1;CNTLON",
    "1;1;SRVON",
    "1;1;OVRD=50",
    "1;9;EXECP1=(450.000,-50.000,200.000,180.000,0.000,90.000)(7,0)",
    "1;9;EXECMVS P1",
    "1;1;STATE",
    "1;1;PPOSF",
    "1;1;HNDON1",
    "1;1;HNDOFF1",
    "1;9;EXECP2=(400.000,0.000,400.000,180.000,0.000,180.000)(7,0)",
    "1;9;EXECMOV P2",
    "1;1;ERRORMES2004",
    "1;1;STOP",
    "1;1;SRVOFF",
    "1;1;CNTLOFF",
    "1;1;CLOSE",
];

#[derive(Debug, Clone)]
enum LineEdit {
    Replace(Index, char),
    Insert(Index, char),
    Delete(Index),
    Truncate(Index),
    /// The `n`-th number becomes `text`.
    Number(Index, String),
    /// The line is repeated `n` times without a terminator (an over-long line).
    Repeat(usize),
}

fn protocol_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(vec![
            ';', '=', '(', ')', ',', '.', '-', '+', 'P', 'e', ' ', '\t', '\r', '\n', '\0', 'é',
            '\u{85}', '0', '9',
        ]),
        any::<char>(),
    ]
}

fn line_edit() -> impl Strategy<Value = LineEdit> {
    prop_oneof![
        3 => (any::<Index>(), protocol_char()).prop_map(|(i, c)| LineEdit::Replace(i, c)),
        2 => (any::<Index>(), protocol_char()).prop_map(|(i, c)| LineEdit::Insert(i, c)),
        2 => any::<Index>().prop_map(LineEdit::Delete),
        1 => any::<Index>().prop_map(LineEdit::Truncate),
        3 => (any::<Index>(), prop_oneof![number_text(), Just(String::new()), Just("00000000001".to_owned()), Just("4294967297".to_owned())])
            .prop_map(|(i, t)| LineEdit::Number(i, t)),
        1 => (2usize..40).prop_map(LineEdit::Repeat),
    ]
}

fn edit_line(line: &str, edits: &[LineEdit]) -> String {
    let mut chars: Vec<char> = line.chars().collect();
    for edit in edits {
        match edit {
            LineEdit::Replace(i, c) if !chars.is_empty() => {
                let k = i.index(chars.len());
                chars[k] = *c;
            }
            LineEdit::Insert(i, c) => chars.insert(i.index(chars.len() + 1), *c),
            LineEdit::Delete(i) if !chars.is_empty() => {
                chars.remove(i.index(chars.len()));
            }
            LineEdit::Truncate(i) => chars.truncate(i.index(chars.len() + 1)),
            LineEdit::Number(i, t) => {
                let s: String = chars.iter().collect();
                let spans = yaml_number_spans(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[i.index(spans.len())];
                    let mut s = s;
                    s.replace_range(a..b, t);
                    chars = s.chars().collect();
                }
            }
            LineEdit::Repeat(n) => chars = chars.repeat(*n),
            _ => {}
        }
    }
    chars.into_iter().collect()
}

/// A request line: a session's request, edited, or random text.
fn request_line() -> impl Strategy<Value = String> {
    prop_oneof![
        5 => prop::sample::select(SESSION.to_vec()).prop_map(str::to_owned),
        4 => (prop::sample::select(SESSION.to_vec()), prop::collection::vec(line_edit(), 1..3))
            .prop_map(|(l, e)| edit_line(l, &e)),
        1 => ".{0,300}",
        1 => prop::collection::vec(any::<u8>(), 0..64)
            .prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
    ]
}

/// The emulator's line splitting (`robot::emu`): what it answers, one reply each, for `stream`:
/// `Some(command)` for a line, `None` for one longer than `max` bytes.
fn expected_requests(stream: &[u8], max: usize) -> Vec<Option<String>> {
    let (mut out, mut pending, mut skipping) = (Vec::new(), Vec::new(), false);
    for &b in stream {
        if b == b'\r' || b == b'\n' {
            if !skipping {
                let line = String::from_utf8_lossy(&pending).trim().to_owned();
                if !line.is_empty() {
                    out.push(Some(line.splitn(3, ';').nth(2).unwrap_or("").to_owned()));
                }
            }
            skipping = false;
            pending.clear();
        } else if !skipping {
            if pending.len() >= max {
                pending.clear();
                skipping = true;
                out.push(None);
            } else {
                pending.push(b);
            }
        }
    }
    out
}

/// The emulator's default longest line, bytes.
const MAX_LINE: usize = 256;

/// Reads one CR-terminated reply; `None` on EOF or after `deadline`.
fn read_reply(reader: &mut BufReader<TcpStream>, deadline: Instant) -> Option<String> {
    let mut buf = Vec::new();
    loop {
        let left = deadline.checked_duration_since(Instant::now())?;
        reader
            .get_ref()
            .set_read_timeout(Some(left.max(Duration::from_millis(1))))
            .unwrap();
        match reader.read_until(b'\r', &mut buf) {
            Ok(0) => return None,
            Ok(_) if buf.last() == Some(&b'\r') => {
                return Some(String::from_utf8_lossy(&buf).trim().to_owned());
            }
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return None,
        }
    }
}

fn well_formed_reply(reply: &str) -> bool {
    reply.starts_with("QoK")
        || reply
            .strip_prefix("QeR")
            .is_some_and(|n| n.len() >= 4 && n.chars().all(|c| c.is_ascii_digit()))
}

static EMULATOR: LazyLock<Emulator> = LazyLock::new(|| {
    let arm = SimArm::new(SimArmConfig {
        time_scale: 0.001,
        tick_s: 0.001,
        ..SimArmConfig::default()
    });
    Emulator::start("127.0.0.1:0", Arc::new(arm)).unwrap()
});

fn connect(addr: SocketAddr) -> (TcpStream, BufReader<TcpStream>) {
    let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).unwrap();
    stream.set_nodelay(true).unwrap();
    let reader = BufReader::new(stream.try_clone().unwrap());
    (stream, reader)
}

/// The emulator still answers a fresh connection.
fn assert_emulator_alive() {
    let (mut s, mut r) = connect(EMULATOR.addr());
    s.write_all(b"1;1;STATE\r").unwrap();
    let reply = read_reply(&mut r, Instant::now() + Duration::from_secs(3));
    assert!(
        reply.as_deref().is_some_and(|r| r.starts_with("QoKSRV=")),
        "the emulator no longer answers: {reply:?}"
    );
}

proptest! {
    #![proptest_config(config(48))]

    /// The emulator answers every line of a random session, edited requests and random text,
    /// with exactly one well-formed reply (`QoK...` or `QeR<number>`), promptly, until `CLOSE`;
    /// it keeps serving, and its log stays bounded.
    #[test]
    fn emulator_answers_every_line_once(
        take_control in any::<bool>(),
        lines in prop::collection::vec(request_line(), 1..12),
        crlf in any::<bool>(),
    ) {
        // Half the sessions start by taking control, so moves and settings get parsed too.
        let opening = if take_control { &SESSION[..3] } else { &[][..] };
        let mut stream = Vec::new();
        for l in opening.iter().copied().chain(lines.iter().map(String::as_str)) {
            stream.extend_from_slice(l.as_bytes());
            stream.extend_from_slice(if crlf { b"\r\n" } else { b"\r" });
        }
        let expected = expected_requests(&stream, MAX_LINE);
        let (mut s, mut r) = connect(EMULATOR.addr());
        s.write_all(&stream).unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        for (k, request) in expected.iter().enumerate() {
            let reply = read_reply(&mut r, deadline);
            prop_assert!(reply.is_some(), "no reply to request {} ({:?}) of {:?}", k, request, expected);
            let reply = reply.unwrap();
            prop_assert!(well_formed_reply(&reply), "reply {:?} to {:?}", reply, request);
            if request.is_none() {
                prop_assert_eq!(reply.as_str(), "QeR1001");
            }
            if request.as_deref() == Some("CLOSE") {
                prop_assert_eq!(read_reply(&mut r, deadline), None, "open after CLOSE");
                break;
            }
        }
        drop(s);
        prop_assert!(EMULATOR.commands().len() <= 10_000);
        assert_emulator_alive();
    }
}

/// A request far longer than a line may be is refused once and skipped; the next line is
/// answered. The emulator never holds more than a line of it.
#[test]
fn emulator_refuses_an_endless_line_and_goes_on() {
    let (mut s, mut r) = connect(EMULATOR.addr());
    let chunk = vec![b'A'; 64 * 1024];
    for _ in 0..64 {
        s.write_all(&chunk).unwrap(); // 4 MiB without a line break
    }
    s.write_all(b"\r1;1;STATE\r").unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    assert_eq!(read_reply(&mut r, deadline).as_deref(), Some("QeR1001"));
    let state = read_reply(&mut r, deadline).unwrap();
    assert!(state.starts_with("QoKSRV="), "{state}");
    assert_memory_bounded();
}

/// A stand-in controller for the client: `OPEN=` and `CNTLON` are accepted, and every other
/// request gets the next of `replies` (sent as given, CR added), or else a normal reply
/// (`STATE` stopped, `PPOSF` at `home`, `QoK`). The requests received come back from the
/// thread.
fn fake_controller(
    replies: Vec<String>,
    home: Pose,
) -> (SocketAddr, std::thread::JoinHandle<Vec<String>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let handle = std::thread::spawn(move || {
        listener.set_nonblocking(true).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        let stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(_) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(_) => return Vec::new(),
            }
        };
        stream.set_nonblocking(false).unwrap();
        let mut writer = stream.try_clone().unwrap();
        let mut reader = BufReader::new(stream);
        let mut replies = replies.into_iter();
        let mut seen = Vec::new();
        while let Some(line) = read_reply(&mut reader, deadline) {
            let command = line.splitn(3, ';').nth(2).unwrap_or("").to_owned();
            let reply = if command.starts_with("OPEN=") || command == "CNTLON" {
                "QoK".to_owned()
            } else if let Some(r) = replies.next() {
                r
            } else if command == "STATE" {
                "QoKSRV=1;MOV=0;OVRD=50;HND=0;ERR=0".to_owned()
            } else if command == "PPOSF" {
                format!(
                    "QoKX;{:.3};Y;{:.3};Z;{:.3};A;{:.3};B;{:.3};C;{:.3};L1;0.00;;7,0;100;0.00;00000000",
                    home.x_mm, home.y_mm, home.z_mm, home.a_deg, home.b_deg, home.c_deg
                )
            } else {
                "QoK".to_owned()
            };
            seen.push(command);
            if writer.write_all(format!("{reply}\r").as_bytes()).is_err() {
                break;
            }
        }
        seen
    });
    (addr, handle)
}

/// Replies a controller could give: well-formed ones, edited ones, random text.
fn reply_line() -> impl Strategy<Value = String> {
    let good = vec![
        "QoK",
        "QoKSRV=1;MOV=0;OVRD=50;HND=0;ERR=0",
        "QoKSRV=1;MOV=1;OVRD=50;HND=1;ERR=0",
        "QoKSRV=0;MOV=0;OVRD=100;HND=0;ERR=2004",
        "QoKX;400.00;Y;0.00;Z;400.00;A;180.00;B;0.00;C;180.00;L1;0.00;;7,0;100;0.00;00000000",
        "QoKX;1.00;Y;2.00;Z;3.00;A;4.00;B;5.00;C;6.00",
        "QeR2004",
        "QeR1000",
        "QoKtarget outside the robot's reach",
    ];
    prop_oneof![
        4 => prop::sample::select(good.clone()).prop_map(str::to_owned),
        4 => (prop::sample::select(good), prop::collection::vec(line_edit(), 1..3))
            .prop_map(|(l, e)| edit_line(l, &e).replace('\r', "")),
        1 => "[^\r]{0,80}",
    ]
}

const CLIENT_READ_TIMEOUT_S: f64 = 0.3;

fn client_for(addr: SocketAddr, home: Pose) -> MelfaClient {
    MelfaClient::new(MelfaConfig {
        addr: addr.to_string(),
        connect_timeout_s: 2.0,
        read_timeout_s: CLIENT_READ_TIMEOUT_S,
        move_timeout_s: 2.0,
        poll_interval_s: 0.001,
        home,
        ..MelfaConfig::default()
    })
}

proptest! {
    #![proptest_config(config(48))]

    /// The client's reply parsing (`STATE`, `PPOSF`, `QeR`/`ERRORMES`) on random replies:
    /// `state()` and a move answer within their timeouts, with `Ok` or an error, never a panic;
    /// a reply that is neither `QoK` nor `QeR` is an error, and a move is done only once its
    /// position was read back.
    #[test]
    fn client_survives_random_replies(
        replies in prop::collection::vec(reply_line(), 1..8),
    ) {
        let home = Pose::new(400.0, 0.0, 400.0, 180.0, 0.0, 180.0);
        let (addr, controller) = fake_controller(replies.clone(), home);
        let outcome = within("MelfaClient", Duration::from_secs(15), move || {
            let client = client_for(addr, home);
            client.connect().unwrap();
            let state = client.state();
            let moved = client.move_linear(&home);
            let _ = client.disconnect();
            (state.map_err(|e| e.to_string()), moved.map_err(|e| e.to_string()))
        });
        let requests = controller.join().unwrap();
        let (state, moved) = outcome;
        if moved.is_ok() {
            // A move is reported done only after the position was read back.
            let exec = requests.iter().position(|r| r == "EXECMVS P1");
            prop_assert!(
                exec.is_some_and(|k| requests[k..].iter().any(|r| r == "PPOSF")),
                "a move was reported done without reading the position back: {:?}", requests
            );
        }
        let first = replies[0].trim();
        if !first.starts_with("QoK") && !first.starts_with("QeR") {
            let message = state.expect_err("a reply that is neither QoK nor QeR was accepted");
            prop_assert!(message.contains("STATE"), "{}", message);
        }
    }
}
