//! RCP session markers: how a bag remembers where each operator session (CONNECT to DISCONNECT) lies.
//!
//! Design. The dialogue itself is in the bag as `/rcp/transcript` (rcp_msgs/msg/RcpLine) messages, but
//! listing sessions from it would mean decoding every chunk. So the writer also stores each session
//! boundary as a small MCAP *metadata record* named [`SESSION_RECORD`], written when it happens (so it
//! survives a crash) and indexed in the summary (so `sessions` reads a few records, not the data):
//!
//! | key          | value                                                    |
//! |--------------|----------------------------------------------------------|
//! | `session_id` | the gateway's session id (RcpLine.session_id), decimal   |
//! | `event`      | `begin` or `end`                                         |
//! | `time_ns`    | log time of the transcript line, ns since the epoch      |
//! | `profile`    | the RCP profile given in CONNECT (on `begin`)            |
//!
//! A split file repeats the `begin` of every session still open, so each file is self-describing;
//! readers merge records of all files by `session_id`. The finished list is also copied into
//! metadata.yaml's `custom_data` under [`SESSIONS_CUSTOM_DATA_KEY`] (YAML text), where rosbag2 tools
//! and `rosbags` (`Reader.metadata.custom`) can see it without knowing MCAP.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Name of the MCAP metadata record of one session boundary.
pub const SESSION_RECORD: &str = "rcp_session";
/// Key in metadata.yaml `custom_data` holding the session list.
pub const SESSIONS_CUSTOM_DATA_KEY: &str = "rcp_sessions";

/// One RCP session as the bag knows it. `end_ns` is `None` while open, or when the recording ended
/// (or crashed) before the session did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Session {
    pub session_id: u32,
    pub profile: String,
    pub start_ns: u64,
    pub end_ns: Option<u64>,
}

/// One session boundary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SessionEvent {
    Begin {
        session_id: u32,
        profile: String,
        time_ns: u64,
    },
    End {
        session_id: u32,
        time_ns: u64,
    },
}

impl SessionEvent {
    /// The metadata record's key/value map.
    pub fn to_record(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        match self {
            SessionEvent::Begin {
                session_id,
                profile,
                time_ns,
            } => {
                m.insert("session_id".into(), session_id.to_string());
                m.insert("event".into(), "begin".into());
                m.insert("time_ns".into(), time_ns.to_string());
                m.insert("profile".into(), profile.clone());
            }
            SessionEvent::End {
                session_id,
                time_ns,
            } => {
                m.insert("session_id".into(), session_id.to_string());
                m.insert("event".into(), "end".into());
                m.insert("time_ns".into(), time_ns.to_string());
            }
        }
        m
    }

    /// Parses a record written by [`Self::to_record`]; the error says which key is wrong.
    pub fn from_record(m: &BTreeMap<String, String>) -> Result<Self, String> {
        let num = |k: &str| -> Result<u64, String> {
            m.get(k)
                .ok_or_else(|| format!("missing `{k}`"))?
                .parse::<u64>()
                .map_err(|e| format!("`{k}`: {e}"))
        };
        let session_id = u32::try_from(num("session_id")?).map_err(|e| format!("`session_id`: {e}"))?;
        let time_ns = num("time_ns")?;
        match m.get("event").map(String::as_str) {
            Some("begin") => Ok(SessionEvent::Begin {
                session_id,
                profile: m.get("profile").cloned().unwrap_or_default(),
                time_ns,
            }),
            Some("end") => Ok(SessionEvent::End { session_id, time_ns }),
            other => Err(format!("`event` is {other:?}, expected begin or end")),
        }
    }
}

/// Folds boundary events (from any number of files, repeats included) into sessions ordered by start.
/// An `end` without a `begin` (the begin was lost with a broken file) still yields a session, starting
/// at the earliest time known.
pub fn sessions_from_events<'a>(events: impl IntoIterator<Item = &'a SessionEvent>) -> Vec<Session> {
    let mut by_id: BTreeMap<(u32, u64), Session> = BTreeMap::new();
    let mut open: BTreeMap<u32, u64> = BTreeMap::new();
    let mut evs: Vec<&SessionEvent> = events.into_iter().collect();
    // Begins before ends at equal times, so a zero-length session still pairs up.
    evs.sort_by_key(|e| match e {
        SessionEvent::Begin { time_ns, .. } => (*time_ns, 0),
        SessionEvent::End { time_ns, .. } => (*time_ns, 1),
    });
    for e in evs {
        match e {
            SessionEvent::Begin {
                session_id,
                profile,
                time_ns,
            } => {
                if by_id.contains_key(&(*session_id, *time_ns)) {
                    continue; // repeated at a split
                }
                open.insert(*session_id, *time_ns);
                by_id.insert(
                    (*session_id, *time_ns),
                    Session {
                        session_id: *session_id,
                        profile: profile.clone(),
                        start_ns: *time_ns,
                        end_ns: None,
                    },
                );
            }
            SessionEvent::End { session_id, time_ns } => {
                if let Some(start) = open.remove(session_id) {
                    if let Some(s) = by_id.get_mut(&(*session_id, start)) {
                        s.end_ns = Some(*time_ns);
                    }
                } else if !by_id.values().any(|s| s.session_id == *session_id && s.end_ns == Some(*time_ns)) {
                    by_id.insert(
                        (*session_id, 0),
                        Session {
                            session_id: *session_id,
                            profile: String::new(),
                            start_ns: 0,
                            end_ns: Some(*time_ns),
                        },
                    );
                }
            }
        }
    }
    let mut v: Vec<Session> = by_id.into_values().collect();
    v.sort_by_key(|s| (s.start_ns, s.session_id));
    v
}

/// Watches transcript lines and says when a session begins or ends. Pure: the recorder feeds it the
/// decoded RcpLine fields and the line's log time.
///
/// A session begins with an operator's `CONNECT <profile>` line and ends with `DISCONNECT`. A second
/// CONNECT on an open session is not a new session (the gateway answers it KO).
#[derive(Debug, Default)]
pub struct SessionTracker {
    open: BTreeMap<u32, String>,
}

impl SessionTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// `inbound` is true for lines from the operator (RcpLine.DIRECTION_IN).
    pub fn observe(&mut self, session_id: u32, inbound: bool, profile: &str, text: &str, time_ns: u64) -> Option<SessionEvent> {
        if !inbound {
            return None;
        }
        let mut words = text.split_ascii_whitespace();
        let keyword = words.next()?.to_ascii_uppercase();
        match keyword.as_str() {
            "CONNECT" if !self.open.contains_key(&session_id) => {
                let given = words.next().unwrap_or(profile).to_string();
                self.open.insert(session_id, given.clone());
                Some(SessionEvent::Begin {
                    session_id,
                    profile: given,
                    time_ns,
                })
            }
            "DISCONNECT" if self.open.remove(&session_id).is_some() => Some(SessionEvent::End { session_id, time_ns }),
            _ => None,
        }
    }

    /// Sessions still open, e.g. to end them when the connection is known to be gone.
    pub fn open_sessions(&self) -> impl Iterator<Item = u32> + '_ {
        self.open.keys().copied()
    }

    /// Forgets a session whose connection dropped without DISCONNECT, giving its end event.
    pub fn close(&mut self, session_id: u32, time_ns: u64) -> Option<SessionEvent> {
        self.open
            .remove(&session_id)
            .map(|_| SessionEvent::End { session_id, time_ns })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_round_trip() {
        for e in [
            SessionEvent::Begin {
                session_id: 4,
                profile: "supervisor".into(),
                time_ns: 17,
            },
            SessionEvent::End {
                session_id: 4,
                time_ns: 99,
            },
        ] {
            assert_eq!(SessionEvent::from_record(&e.to_record()), Ok(e));
        }
    }

    #[test]
    fn bad_records_say_what_is_wrong() {
        let mut m = SessionEvent::End {
            session_id: 1,
            time_ns: 2,
        }
        .to_record();
        m.insert("time_ns".into(), "soon".into());
        let err = SessionEvent::from_record(&m).expect_err("bad time");
        assert!(err.contains("time_ns"), "{err}");
    }

    #[test]
    fn tracker_pairs_connect_and_disconnect_and_ignores_replies() {
        let mut t = SessionTracker::new();
        assert_eq!(t.observe(1, false, "", "OK RCP 1.0", 1), None);
        assert_eq!(
            t.observe(1, true, "", "connect operator", 2),
            Some(SessionEvent::Begin {
                session_id: 1,
                profile: "operator".into(),
                time_ns: 2
            })
        );
        assert_eq!(t.observe(1, true, "", "CONNECT again", 3), None);
        assert_eq!(t.observe(2, true, "", "DISCONNECT", 4), None);
        assert_eq!(
            t.observe(1, true, "", "DISCONNECT", 5),
            Some(SessionEvent::End { session_id: 1, time_ns: 5 })
        );
    }

    #[test]
    fn repeated_begins_from_split_files_give_one_session() {
        let b = SessionEvent::Begin {
            session_id: 3,
            profile: "p".into(),
            time_ns: 10,
        };
        let e = SessionEvent::End { session_id: 3, time_ns: 30 };
        let open = SessionEvent::Begin {
            session_id: 5,
            profile: "q".into(),
            time_ns: 20,
        };
        let s = sessions_from_events([&b, &open, &b, &e, &open]);
        assert_eq!(
            s,
            vec![
                Session {
                    session_id: 3,
                    profile: "p".into(),
                    start_ns: 10,
                    end_ns: Some(30)
                },
                Session {
                    session_id: 5,
                    profile: "q".into(),
                    start_ns: 20,
                    end_ns: None
                },
            ]
        );
    }
}
