//! What `rcp` needs to resume its gateway session after the connection drops, sans-IO: the CONNECT it sent
//! (profile and secret, held in memory only) and the token of the answer. After a drop, the console reconnects
//! and sends [`Resume::line`] (`CONNECT <profile> [<secret>] RESUME <token>`): the session goes on with its
//! control lock and commands, and the lines the gateway kept for it follow the answer.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use rcp_protocol::{decode_server_line, parse_tagged_line, Command, KoCode, Reply, ReplyBody, ServerLine};

use crate::conn::{Connection, ServerEvent, TlsOptions};
use crate::secret::redact;
use crate::track::session_token;

/// How long a dropped session is worth resuming: the gateway's default `resume_grace_s`.
pub const RESUME_FOR: Duration = Duration::from_secs(300);
const RETRY_FIRST: Duration = Duration::from_millis(500);
const RETRY_MAX: Duration = Duration::from_secs(5);

/// Where the client connects, for reconnecting.
#[derive(Debug, Clone)]
pub struct Target {
    pub addr: String,
    pub timeout: Duration,
    pub tls: Option<TlsOptions>,
}

/// Connects to `target` again (waits of 0.5 s doubling to 5 s, for at most [`RESUME_FOR`] or until `give_up`
/// says so) and sends `line`, the resume; the new connection's lines go to `events`. `say` hears each attempt.
pub fn reconnect<E: From<ServerEvent> + Send + 'static>(
    target: &Target,
    line: &str,
    events: &mpsc::Sender<E>,
    give_up: impl Fn() -> bool,
    say: &mut impl FnMut(String),
) -> Option<Connection> {
    let until = Instant::now() + RESUME_FOR;
    let mut wait = RETRY_FIRST;
    while Instant::now() < until && !give_up() {
        std::thread::sleep(wait);
        match Connection::open_with(&target.addr, target.timeout, target.tls.as_ref(), events.clone()) {
            Ok(mut c) => match c.send_line(line) {
                Ok(()) => {
                    say(format!("connected to {} again; {}", c.peer, redact(line)));
                    return Some(c);
                }
                Err(e) => say(format!("reconnecting: {e}")),
            },
            Err(e) => say(format!("reconnecting: {e}; next try in {:.1} s", (wait * 2).min(RETRY_MAX).as_secs_f64())),
        }
        wait = (wait * 2).min(RETRY_MAX);
    }
    None
}

/// The session to resume, as far as the lines seen tell.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Resume {
    /// `CONNECT <profile> [<secret>]`, the last one sent.
    connect: Option<String>,
    token: Option<String>,
}

impl Resume {
    pub fn new() -> Self {
        Self::default()
    }

    /// A line the client sent: a CONNECT is kept (its secret too, for the resume); DISCONNECT ends the session.
    pub fn sent(&mut self, line: &str) {
        match parse_tagged_line(line.as_bytes()).0 {
            Ok(Command::Connect { profile, secret, resume: _ }) => {
                self.connect = Some(match secret {
                    Some(secret) => format!("CONNECT {profile} {secret}"),
                    None => format!("CONNECT {profile}"),
                });
            }
            Ok(Command::Disconnect) => *self = Self::default(),
            _ => {}
        }
    }

    /// A line from the gateway: a CONNECT answer's token is the one to resume with (each resume gives a new one);
    /// `UNKNOWN_SESSION` means there is nothing left to resume.
    pub fn received(&mut self, line: &str) {
        if let Some(token) = session_token(line) {
            self.token = Some(token);
        } else if matches!(
            decode_server_line(line),
            Ok(ServerLine::Reply(Reply { body: ReplyBody::Ko { code: KoCode::UnknownSession, .. }, .. }))
        ) {
            self.token = None;
        }
    }

    /// The line that resumes the session on a new connection, once there is a session to resume.
    pub fn line(&self) -> Option<String> {
        Some(format!("{} RESUME {}", self.connect.as_ref()?, self.token.as_ref()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOKEN: &str = "0123456789abcdef0123456789abcdef";

    #[test]
    fn the_session_is_resumed_with_the_connect_sent_and_the_latest_token() {
        let mut r = Resume::new();
        assert_eq!(r.line(), None);
        r.sent("connect operator hoap3 #c");
        assert_eq!(r.line(), None, "no token yet");
        r.received(&format!("OK COMMAND 1 COMPLETED SESSION 4 PROFILE operator CONTROL TOKEN {TOKEN} #c"));
        assert_eq!(r.line(), Some(format!("CONNECT operator hoap3 RESUME {TOKEN}")));
        r.sent("MOVE WALKING FORWARD 2 STEPS");
        r.received("OK COMMAND 2 QUEUED");
        let fresh = "fedcba9876543210fedcba9876543210";
        r.received(&format!("OK COMMAND 9 COMPLETED SESSION 4 PROFILE operator CONTROL TOKEN {fresh} RESUMED 2"));
        assert_eq!(r.line(), Some(format!("CONNECT operator hoap3 RESUME {fresh}")));
        r.received("KO COMMAND 10 UNKNOWN_SESSION no session of profile operator to resume with that token");
        assert_eq!(r.line(), None);
    }

    #[test]
    fn disconnect_leaves_nothing_to_resume() {
        let mut r = Resume::new();
        r.sent("CONNECT observer");
        r.received(&format!("OK COMMAND 1 COMPLETED SESSION 2 PROFILE observer QUERY TOKEN {TOKEN}"));
        assert_eq!(r.line(), Some(format!("CONNECT observer RESUME {TOKEN}")));
        r.sent("DISCONNECT");
        assert_eq!(r.line(), None);
    }
}
