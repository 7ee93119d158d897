//! The vision server's line protocol, version 1 (`docs/formats.md`, "Vision server"): one
//! request per line, one reply per line, ASCII, fields separated by spaces. A reply starts
//! `OK` or `ERR <code> <text>`.

/// The protocol's version, in `VERSION`'s reply.
pub const PROTOCOL_VERSION: u32 = 1;

/// The longest request line read, bytes (CR/LF excluded).
pub const MAX_LINE_BYTES: usize = 256;

/// How a robot reports the pick it was given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PickReport {
    /// The spring was lifted out.
    Held,
    /// The fingers closed on nothing.
    Missed,
    /// A collision stop on the way down.
    Collision,
    /// The spring was lifted and dropped.
    Dropped,
    /// Two springs came up together.
    Double,
    /// The robot did not run the pick (out of its reach, the operator stopped it).
    NotRun,
}

impl PickReport {
    /// The report's word in the protocol.
    #[must_use]
    pub fn word(self) -> &'static str {
        match self {
            Self::Held => "held",
            Self::Missed => "missed",
            Self::Collision => "collision",
            Self::Dropped => "dropped",
            Self::Double => "double",
            Self::NotRun => "not-run",
        }
    }

    fn parse(word: &str) -> Option<Self> {
        [
            Self::Held,
            Self::Missed,
            Self::Collision,
            Self::Dropped,
            Self::Double,
            Self::NotRun,
        ]
        .into_iter()
        .find(|r| r.word().eq_ignore_ascii_case(word))
    }
}

/// A request of a client.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// The protocol and program version.
    Version,
    /// The server's state.
    Status,
    /// Take control (with the server's token when it has one).
    Control {
        /// The token given.
        token: Option<String>,
    },
    /// Give control up.
    Release,
    /// Capture a pair, detect and decide the next move.
    Trigger,
    /// The move decided at the last trigger.
    Next,
    /// How the move of result `id` went.
    Result {
        /// The result the move was given for.
        id: u64,
        /// For a pick, how it went; for a push, `Held` stands for "done".
        report: PickReport,
    },
    /// In the simulated cell: the simulated arm runs the move of result `id`.
    Execute {
        /// The result the move was given for.
        id: u64,
    },
    /// Close the connection.
    Quit,
}

/// Why a request line was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The status code (`docs/formats.md` lists them).
    pub code: u16,
    /// What is wrong, in words.
    pub text: String,
}

impl Refusal {
    /// A refusal of `code` saying `text`.
    #[must_use]
    pub fn new(code: u16, text: impl Into<String>) -> Self {
        Self {
            code,
            text: text.into(),
        }
    }

    /// The reply line (without its end of line).
    #[must_use]
    pub fn line(&self) -> String {
        format!("ERR {} {}", self.code, self.text)
    }
}

/// A malformed request.
pub const BAD_REQUEST: u16 = 400;
/// A wrong or missing token.
pub const BAD_TOKEN: u16 = 401;
/// Another client has control, or this one has not taken it.
pub const NOT_CONTROLLER: u16 = 403;
/// A request out of order (`NEXT` before `TRIGGER`, a stale result id).
pub const OUT_OF_ORDER: u16 = 409;
/// A request line too long.
pub const TOO_LONG: u16 = 413;
/// Too many requests or clients.
pub const TOO_MANY: u16 = 429;
/// The source or the detection failed.
pub const FAILED: u16 = 500;
/// The server cannot do it with what it has (no camera-to-robot calibration, not simulated).
pub const UNAVAILABLE: u16 = 503;

impl Request {
    /// Parses one request line (its end of line removed).
    ///
    /// # Errors
    /// A [`Refusal`] with [`BAD_REQUEST`] naming what is wrong.
    pub fn parse(line: &str) -> Result<Self, Refusal> {
        let mut words = line.split_ascii_whitespace();
        let Some(command) = words.next() else {
            return Err(Refusal::new(BAD_REQUEST, "empty request"));
        };
        let args: Vec<&str> = words.collect();
        let command = command.to_ascii_uppercase();
        let want = |n: usize| {
            if args.len() == n {
                Ok(())
            } else {
                Err(Refusal::new(
                    BAD_REQUEST,
                    format!("{command} takes {n} argument(s), got {}", args.len()),
                ))
            }
        };
        let id = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| Refusal::new(BAD_REQUEST, format!("`{s}` is not a result id")))
        };
        match command.as_str() {
            "VERSION" => want(0).map(|()| Self::Version),
            "STATUS" => want(0).map(|()| Self::Status),
            "CONTROL" if args.len() > 1 => Err(Refusal::new(
                BAD_REQUEST,
                format!(
                    "CONTROL takes at most 1 argument (the token), got {}",
                    args.len()
                ),
            )),
            "CONTROL" => Ok(Self::Control {
                token: args.first().map(|t| (*t).to_owned()),
            }),
            "RELEASE" => want(0).map(|()| Self::Release),
            "TRIGGER" => want(0).map(|()| Self::Trigger),
            "NEXT" => want(0).map(|()| Self::Next),
            "RESULT" => {
                want(2)?;
                let report = PickReport::parse(args[1]).ok_or_else(|| {
                    Refusal::new(
                        BAD_REQUEST,
                        format!(
                            "`{}` is not a result (held, missed, collision, dropped, double, \
                             not-run)",
                            args[1]
                        ),
                    )
                })?;
                Ok(Self::Result {
                    id: id(args[0])?,
                    report,
                })
            }
            "EXECUTE" => {
                want(1)?;
                Ok(Self::Execute { id: id(args[0])? })
            }
            "QUIT" => want(0).map(|()| Self::Quit),
            _ => Err(Refusal::new(
                BAD_REQUEST,
                format!("unknown command `{}`", printable(&command)),
            )),
        }
    }

    /// Whether any client may send it (the others need control).
    #[must_use]
    pub fn read_only(&self) -> bool {
        matches!(
            self,
            Self::Version | Self::Status | Self::Control { .. } | Self::Release | Self::Quit
        )
    }
}

/// `text` cut to 40 characters with anything but printable ASCII shown as `?`, for echoing
/// a client's words back.
#[must_use]
pub fn printable(text: &str) -> String {
    text.chars()
        .take(40)
        .map(|c| if c.is_ascii_graphic() { c } else { '?' })
        .collect()
}

/// A robot pose as the protocol writes it: `x,y,z,a,b,c` (mm and degrees, two decimals).
#[must_use]
pub fn pose_field(p: &crate::robot::Pose) -> String {
    format!(
        "{:.2},{:.2},{:.2},{:.2},{:.2},{:.2}",
        p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_parse_and_bad_ones_say_why() {
        assert_eq!(Request::parse("version"), Ok(Request::Version));
        assert_eq!(
            Request::parse("CONTROL s3cret"),
            Ok(Request::Control {
                token: Some("s3cret".to_owned())
            })
        );
        assert_eq!(
            Request::parse("RESULT 12 missed"),
            Ok(Request::Result {
                id: 12,
                report: PickReport::Missed
            })
        );
        for (line, says) in [
            ("", "empty"),
            ("FLY", "unknown command `FLY`"),
            ("RESULT 1", "takes 2"),
            ("RESULT x held", "not a result id"),
            ("RESULT 1 maybe", "not a result"),
            ("NEXT now", "takes 0"),
            ("\u{7}\u{1b}[2J", "unknown command `??[2J`"),
        ] {
            let e = Request::parse(line).unwrap_err();
            assert_eq!(e.code, BAD_REQUEST);
            assert!(e.text.contains(says), "{line:?}: {}", e.text);
        }
        assert!(Request::Status.read_only() && !Request::Trigger.read_only());
    }
}
