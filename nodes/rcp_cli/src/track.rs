//! Which reply belongs to which line a client sent, and the state each command is in: sans-IO, shared by the
//! terminal client (to know when a script's commands are all done) and the HMI (to show every command's state).
//!
//! Lines are paired with replies by client tag: [`CommandTracker::tagged`] ends each line without a tag of its
//! own with the tracker's (`#_<n>`), and the gateway ends every line about that command with it. A line sent
//! untagged ([`CommandTracker::sent`]) is paired by order: the gateway answers untagged lines in the order it read
//! them, so the first reply without a tag carrying an id the client has not seen is the answer to its oldest
//! untagged line still without an id. Later replies with a known id (STARTED, COMPLETED, ...) move the same
//! command on, tagged or not.
//!
//! A line the delay relay refuses (`KO LINK BUFFER_FULL ...; line not sent: <its start>`) never reaches the
//! gateway and gets no id: the refusal carries the line's tag, or, for an untagged line, it is the oldest
//! unanswered untagged line that begins as the refusal quotes it. It fails there, so that the replies after it
//! still pair with their own lines.

use std::collections::{BTreeMap, VecDeque};

use rcp_protocol::{decode_server_line, split_reply_tag, ReplyBody, ServerLine};

/// Where one command stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CommandState {
    /// Sent, no reply yet (it may be crossing the link).
    Sent,
    /// A motion in the robot-side queue.
    Queued,
    /// Running.
    Started,
    /// A GRAB asking which strategy to use (`SELECT STRATEGY FOR ...`), best first.
    ChoosingStrategy(Vec<String>),
    /// Finished, with the immediate command's result if any.
    Completed(Option<String>),
    /// `KO`, with its code and text.
    Failed { code: String, text: String },
    /// Ended by another command.
    Interrupted { by: u64 },
}

impl CommandState {
    /// No further reply will come for it.
    pub fn is_final(&self) -> bool {
        matches!(self, CommandState::Completed(_) | CommandState::Failed { .. } | CommandState::Interrupted { .. })
    }

    /// One word for logs and the page: `SENT`, `QUEUED`, `STARTED`, `CHOOSING`, `COMPLETED`, `KO`, `INTERRUPTED`.
    pub fn word(&self) -> &'static str {
        match self {
            CommandState::Sent => "SENT",
            CommandState::Queued => "QUEUED",
            CommandState::Started => "STARTED",
            CommandState::ChoosingStrategy(_) => "CHOOSING",
            CommandState::Completed(_) => "COMPLETED",
            CommandState::Failed { .. } => "KO",
            CommandState::Interrupted { .. } => "INTERRUPTED",
        }
    }
}

/// One line the client sent and what became of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackedCommand {
    /// Position among the lines sent on this connection, from 0.
    pub index: usize,
    /// The line as the user wrote it (with a tag of its own, not with the tracker's).
    pub text: String,
    /// The tag its replies carry, if it was sent with one.
    pub tag: Option<String>,
    /// The gateway's command id, once its first reply came.
    pub id: Option<u64>,
    pub state: CommandState,
}

/// The tracker's own tags are this and the line's index (`#_7`).
const AUTO_TAG: &str = "_";

/// A server line as a person should see it: without the tracker's own tag (a tag the user wrote stays, and so
/// does the robot time after it).
pub fn shown(line: &str) -> std::borrow::Cow<'_, str> {
    let s = rcp_protocol::split_reply_suffixes(line);
    let own = s.tag.and_then(|t| t.strip_prefix(AUTO_TAG)).is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    match (own, s.time) {
        (true, Some(time)) => format!("{} @{time}", s.text).into(),
        (true, None) => s.text.into(),
        (false, _) => line.trim_end_matches(['\r', '\n']).into(),
    }
}

/// The resume token of a CONNECT's answer (`OK COMMAND <id> COMPLETED SESSION <n> PROFILE <p> <role> TOKEN
/// <token> [RESUMED <k> ...]`): what `CONNECT <profile> [<secret>] RESUME <token>` needs after a dropped
/// connection. `None` for any other line.
pub fn session_token(line: &str) -> Option<String> {
    let (body, _) = split_reply_tag(line);
    let Ok(ServerLine::Reply(reply)) = decode_server_line(body) else { return None };
    let ReplyBody::Completed(Some(result)) = reply.body else { return None };
    if !result.starts_with("SESSION ") {
        return None;
    }
    let mut words = result.split(' ').skip_while(|w| *w != "TOKEN").skip(1);
    words.next().filter(|t| !t.is_empty()).map(str::to_owned)
}

/// What the relay says after a line it did not send: the line's start follows.
const NOT_SENT: &str = "; line not sent: ";

/// The change one server line made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Update {
    pub index: usize,
    /// The gateway's id; 0 for a line that never reached the gateway (refused by the relay).
    pub id: u64,
    pub state: CommandState,
}

/// The commands of one connection.
#[derive(Debug, Clone, Default)]
pub struct CommandTracker {
    commands: Vec<TrackedCommand>,
    /// Indices of sent lines without an id yet, oldest first.
    unanswered: VecDeque<usize>,
    by_id: BTreeMap<u64, usize>,
}

impl CommandTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// Records a line as sent as it is; returns its index. A tag of its own pairs its replies; without one they
    /// are paired by order.
    pub fn sent(&mut self, text: &str) -> usize {
        // A malformed tag is none: the gateway answers that line SYNTAX, untagged, in order.
        let tag = rcp_protocol::split_tag(text.as_bytes()).ok().and_then(|(_, tag)| tag).map(|t| t.as_str().to_owned());
        let index = self.commands.len();
        self.commands.push(TrackedCommand { index, text: text.to_owned(), tag, id: None, state: CommandState::Sent });
        self.unanswered.push_back(index);
        index
    }

    /// Records a line to send, and returns its index and the line to put on the wire: ended with the tracker's
    /// own tag (`#_<index>`) unless it has one of its own, so its replies are paired by tag.
    pub fn tagged(&mut self, text: &str) -> (usize, String) {
        let text = text.trim_end_matches(['\r', '\n']);
        let index = self.sent(text);
        if self.commands[index].tag.is_some() {
            return (index, text.to_owned());
        }
        let tag = format!("{AUTO_TAG}{index}");
        let wire = format!("{text} #{tag}");
        self.commands[index].tag = Some(tag);
        (index, wire)
    }

    /// Reads one server line (undecodable lines change nothing).
    pub fn received(&mut self, line: &str) -> Option<Update> {
        let (body, tag) = split_reply_tag(line);
        if let Some(refusal) = body.strip_prefix("KO LINK ") {
            return self.not_sent(refusal, tag);
        }
        match decode_server_line(body).ok()? {
            ServerLine::Reply(reply) => {
                let state = match reply.body {
                    ReplyBody::Queued => CommandState::Queued,
                    ReplyBody::Started => CommandState::Started,
                    ReplyBody::Completed(result) => CommandState::Completed(result),
                    ReplyBody::InterruptedBy(by) => CommandState::Interrupted { by: by.0 },
                    ReplyBody::Ko { code, text } => CommandState::Failed { code: code.to_string(), text },
                };
                self.set(reply.id.0, tag, state)
            }
            ServerLine::SelectStrategy(select) => {
                self.set(select.command.0, tag, CommandState::ChoosingStrategy(select.strategies))
            }
            ServerLine::Greeting(_) | ServerLine::Refusal(_) | ServerLine::Notify { .. } => None,
        }
    }

    /// A relay refusal of one line: `<CODE> <text>; line not sent: <the line's first bytes>`, with the line's tag.
    fn not_sent(&mut self, refusal: &str, tag: Option<&str>) -> Option<Update> {
        let (_, quoted) = refusal.rsplit_once(NOT_SENT)?;
        let quoted = quoted.trim();
        let at = match tag {
            Some(tag) => self.unanswered.iter().position(|&i| self.commands[i].tag.as_deref() == Some(tag))?,
            None => self
                .unanswered
                .iter()
                .position(|&i| self.commands[i].tag.is_none() && self.commands[i].text.trim().starts_with(quoted))?,
        };
        let index = self.unanswered.remove(at)?;
        let (code, text) = refusal.split_once(' ').unwrap_or((refusal, ""));
        let state = CommandState::Failed { code: format!("LINK {code}"), text: text.to_owned() };
        self.commands[index].state = state.clone();
        Some(Update { index, id: 0, state })
    }

    /// The line a reply is about: by id once known, else the unanswered line with the reply's tag, else (no tag)
    /// the oldest unanswered untagged line, or the oldest unanswered line when all are tagged (a gateway that does
    /// not repeat tags).
    fn set(&mut self, id: u64, tag: Option<&str>, state: CommandState) -> Option<Update> {
        let index = match self.by_id.get(&id) {
            Some(&i) => i,
            None => {
                let commands = &self.commands;
                let at = self.unanswered.iter().position(|&i| commands[i].tag.as_deref() == tag).or_else(|| {
                    // A gateway that does not repeat tags answers every line in order.
                    tag.is_none().then_some(0).filter(|_| !self.unanswered.is_empty())
                })?;
                let i = self.unanswered.remove(at)?;
                self.by_id.insert(id, i);
                self.commands[i].id = Some(id);
                i
            }
        };
        let c = &mut self.commands[index];
        // A late QUEUED or STARTED never takes a finished command back (it cannot happen with a correct gateway,
        // and showing a command as running again would mislead the operator).
        if c.state.is_final() && !state.is_final() {
            return None;
        }
        c.state = state.clone();
        Some(Update { index, id, state })
    }

    pub fn commands(&self) -> &[TrackedCommand] {
        &self.commands
    }

    pub fn by_id(&self, id: u64) -> Option<&TrackedCommand> {
        self.by_id.get(&id).map(|&i| &self.commands[i])
    }

    /// Every line sent has its final reply.
    pub fn all_final(&self) -> bool {
        self.commands.iter().all(|c| c.state.is_final())
    }

    /// Commands still waiting for a reply or running.
    pub fn open(&self) -> impl Iterator<Item = &TrackedCommand> {
        self.commands.iter().filter(|c| !c.state.is_final())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_token_of_a_connect_answer_is_read_back() {
        let token = "0123456789abcdef0123456789abcdef";
        assert_eq!(session_token(&format!("OK COMMAND 2 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {token}")).as_deref(), Some(token));
        assert_eq!(session_token(&format!("OK COMMAND 9 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {token} RESUMED 3 #_4 @12.500")).as_deref(), Some(token));
        for other in ["OK COMMAND 2 COMPLETED SESSION 1 PROFILE operator CONTROL", "OK COMMAND 3 COMPLETED TOKEN x", "NOTIFY LINK DOWN"] {
            assert_eq!(session_token(other), None, "{other}");
        }
    }


    #[test]
    fn replies_are_matched_to_lines_in_order_and_move_commands_on() {
        let mut t = CommandTracker::new();
        assert_eq!(t.received("OK RCP 1.0 rcp_gateway ready, session 1"), None);
        t.sent("CONNECT operator hoap3");
        t.sent("MOVE WALKING FORWARD 2 STEPS");
        t.sent("QUERY POSITION");
        assert!(!t.all_final());
        let u = t.received("OK COMMAND 7 COMPLETED SESSION 1 PROFILE operator CONTROL").expect("update");
        assert_eq!((u.index, u.id), (0, 7));
        assert_eq!(t.received("OK COMMAND 8 QUEUED").map(|u| (u.index, u.state)), Some((1, CommandState::Queued)));
        // The query's answer overtakes the walk's completion: it is the next unanswered line.
        assert_eq!(t.received("OK COMMAND 9 COMPLETED POSITION 0.000 0.000 1.000").map(|u| u.index), Some(2));
        assert_eq!(t.received("NOTIFY PROGRESS 8 0.50 step 1 of 2"), None);
        assert_eq!(t.received("OK COMMAND 8 STARTED").map(|u| u.index), Some(1));
        assert!(!t.all_final());
        assert_eq!(t.open().map(|c| c.index).collect::<Vec<_>>(), vec![1]);
        t.received("OK COMMAND 8 COMPLETED");
        assert!(t.all_final());
        assert_eq!(t.by_id(9).map(|c| c.text.as_str()), Some("QUERY POSITION"));
        assert_eq!(t.by_id(9).map(|c| c.state.clone()), Some(CommandState::Completed(Some("POSITION 0.000 0.000 1.000".into()))));
    }

    #[test]
    fn a_line_the_relay_did_not_send_fails_and_the_replies_after_it_keep_their_lines() {
        let mut t = CommandTracker::new();
        t.sent("QUERY POSITION");
        let long = format!("SET step_length 0.04 {}", "x".repeat(60));
        t.sent(&long);
        t.sent("QUERY PARAM step_length");
        // The relay refused the second line at once, quoting its first 40 bytes.
        let quoted: String = long.chars().take(40).collect();
        let u = t.received(&format!("KO LINK BUFFER_FULL uplink holds 1048500 bytes (limit 1048576); line not sent: {quoted}")).expect("refusal");
        assert_eq!((u.index, u.id), (1, 0));
        assert_eq!(u.state, CommandState::Failed { code: "LINK BUFFER_FULL".into(), text: "uplink holds 1048500 bytes (limit 1048576); line not sent: ".to_owned() + &quoted });
        // The gateway answers the lines it got, in order: each pairs with its own line.
        assert_eq!(t.received("OK COMMAND 4 COMPLETED POSITION 0.000 0.000 1.000").map(|u| u.index), Some(0));
        assert_eq!(t.received("OK COMMAND 5 COMPLETED 0.04").map(|u| u.index), Some(2));
        assert!(t.all_final());
        // A refusal that quotes no line of ours, or another KO LINK, changes nothing.
        assert_eq!(t.received("KO LINK DOWN the uplink never comes back up; line not sent: MOVE HEAD UP 10 DEGREES"), None);
        assert_eq!(t.received("KO LINK GATEWAY_UNREACHABLE the gateway at 127.0.0.1:4747 refused: connection refused"), None);
    }

    #[test]
    fn strategy_choice_ko_and_interruption_are_states() {
        let mut t = CommandTracker::new();
        t.sent("GRAB OBJECT(antenna)");
        t.sent("bogus");
        t.received("OK COMMAND 21 QUEUED");
        let u = t.received("KO COMMAND 22 UNKNOWN_COMMAND bogus is no command").expect("ko");
        assert_eq!(u.state, CommandState::Failed { code: "UNKNOWN_COMMAND".into(), text: "bogus is no command".into() });
        let u = t.received("SELECT STRATEGY FOR 21 [right_arm, left_arm]").expect("select");
        assert_eq!(u.state, CommandState::ChoosingStrategy(vec!["right_arm".into(), "left_arm".into()]));
        assert_eq!(u.state.word(), "CHOOSING");
        t.sent("DIRECT STOP");
        t.received("OK COMMAND 21 INTERRUPTEDBY 23");
        // A stale STARTED after the end changes nothing.
        assert_eq!(t.received("OK COMMAND 21 STARTED"), None);
        t.received("OK COMMAND 23 COMPLETED");
        assert!(t.all_final());
        assert_eq!(t.commands()[0].state, CommandState::Interrupted { by: 23 });
        // Replies nobody asked for are ignored rather than pinned on a line.
        assert_eq!(t.received("OK COMMAND 99 COMPLETED"), None);
    }

    #[test]
    fn tagged_lines_pair_by_tag_whatever_the_order_of_their_replies() {
        let mut t = CommandTracker::new();
        let (_, query) = t.tagged("QUERY PARAM step_length");
        assert_eq!(query, "QUERY PARAM step_length #_0");
        let (_, walk) = t.tagged("MOVE WALKING FORWARD 2 STEPS");
        let (stop, own) = t.tagged("STOP #mine");
        assert_eq!((walk.as_str(), own.as_str()), ("MOVE WALKING FORWARD 2 STEPS #_1", "STOP #mine"));
        let plain = t.sent("QUERY POSITION");
        // The STOP's answer comes first: it is paired by its own tag, not taken for the query's.
        let u = t.received("OK COMMAND 12 COMPLETED #mine").expect("stop");
        assert_eq!((u.index, u.id), (stop, 12));
        // An untagged reply pairs with the untagged line, never with a tagged one.
        assert_eq!(t.received("OK COMMAND 13 COMPLETED POSITION 0.000 0.000 1.000").map(|u| u.index), Some(plain));
        assert_eq!(t.received("OK COMMAND 11 QUEUED #_1").map(|u| u.index), Some(1));
        // Once the id is known, a reply without the tag still finds its line.
        assert_eq!(t.received("OK COMMAND 11 STARTED").map(|u| u.index), Some(1));
        assert_eq!(t.received("OK COMMAND 10 COMPLETED PARAM step_length 0.03 #_0").map(|u| (u.index, u.id)), Some((0, 10)));
        // A tag of nobody's line changes nothing.
        assert_eq!(t.received("OK COMMAND 99 COMPLETED #_42"), None);
        assert_eq!(t.commands()[2].text, "STOP #mine");
        assert_eq!(t.commands()[1].text, "MOVE WALKING FORWARD 2 STEPS", "the text is the user's, without the tracker's tag");
    }

    #[test]
    fn a_relay_refusal_pairs_by_the_tag_it_carries() {
        let mut t = CommandTracker::new();
        t.tagged("QUERY POSITION");
        t.tagged("MOVE HEAD UP 10 DEGREES");
        let u = t.received("KO LINK DOWN the uplink never comes back up; line not sent: MOVE HEAD UP 10 DEGREES #_1 #_1").expect("refusal");
        assert_eq!((u.index, u.id), (1, 0));
        assert!(matches!(u.state, CommandState::Failed { ref code, .. } if code == "LINK DOWN"));
        assert_eq!(t.received("OK COMMAND 4 COMPLETED POSITION 0.000 0.000 1.000 #_0").map(|u| u.index), Some(0));
        assert!(t.all_final());
    }

    #[test]
    fn only_the_trackers_own_tags_are_hidden_from_people() {
        assert_eq!(shown("OK COMMAND 5 QUEUED #_12\r\n"), "OK COMMAND 5 QUEUED");
        assert_eq!(shown("OK COMMAND 5 QUEUED #mine"), "OK COMMAND 5 QUEUED #mine");
        assert_eq!(shown("OK COMMAND 5 QUEUED #_x"), "OK COMMAND 5 QUEUED #_x");
        assert_eq!(shown("NOTIFY LINK UP"), "NOTIFY LINK UP");
        assert_eq!(shown("OK COMMAND 5 QUEUED #_12 @1766400000.125"), "OK COMMAND 5 QUEUED @1766400000.125");
    }
}
