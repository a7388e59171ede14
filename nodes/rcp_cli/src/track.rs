//! Which reply belongs to which line a client sent, and the state each command is in: sans-IO, shared by the
//! terminal client (to know when a script's commands are all done) and the HMI (to show every command's state).
//!
//! The gateway numbers every line it receives and answers lines in the order it read them, so the first reply
//! carrying an id the client has not seen is the answer to its oldest line still without an id. Later replies
//! with that id (STARTED, COMPLETED, ...) move the same command on.
//!
//! A line the delay relay refuses (`KO LINK BUFFER_FULL ...; line not sent: <its start>`) never reaches the
//! gateway and gets no id: it is the oldest unanswered line that begins as the refusal quotes it, and it fails
//! there, so that the replies after it still pair with their own lines.

use std::collections::{BTreeMap, VecDeque};

use rcp_protocol::{decode_server_line, ReplyBody, ServerLine};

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
    pub text: String,
    /// The gateway's command id, once its first reply came.
    pub id: Option<u64>,
    pub state: CommandState,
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

    /// Records a line as sent; returns its index.
    pub fn sent(&mut self, text: &str) -> usize {
        let index = self.commands.len();
        self.commands.push(TrackedCommand { index, text: text.to_owned(), id: None, state: CommandState::Sent });
        self.unanswered.push_back(index);
        index
    }

    /// Reads one server line (undecodable lines change nothing).
    pub fn received(&mut self, line: &str) -> Option<Update> {
        if let Some(refusal) = line.strip_prefix("KO LINK ") {
            return self.not_sent(refusal);
        }
        match decode_server_line(line).ok()? {
            ServerLine::Reply(reply) => {
                let state = match reply.body {
                    ReplyBody::Queued => CommandState::Queued,
                    ReplyBody::Started => CommandState::Started,
                    ReplyBody::Completed(result) => CommandState::Completed(result),
                    ReplyBody::InterruptedBy(by) => CommandState::Interrupted { by: by.0 },
                    ReplyBody::Ko { code, text } => CommandState::Failed { code: code.to_string(), text },
                };
                self.set(reply.id.0, state)
            }
            ServerLine::SelectStrategy(select) => self.set(select.command.0, CommandState::ChoosingStrategy(select.strategies)),
            ServerLine::Greeting(_) | ServerLine::Refusal(_) | ServerLine::Notify { .. } => None,
        }
    }

    /// A relay refusal of one line: `<CODE> <text>; line not sent: <the line's first bytes>`.
    fn not_sent(&mut self, refusal: &str) -> Option<Update> {
        let (_, quoted) = refusal.rsplit_once(NOT_SENT)?;
        let quoted = quoted.trim();
        let at = self.unanswered.iter().position(|&i| self.commands[i].text.trim().starts_with(quoted))?;
        let index = self.unanswered.remove(at)?;
        let (code, text) = refusal.split_once(' ').unwrap_or((refusal, ""));
        let state = CommandState::Failed { code: format!("LINK {code}"), text: text.to_owned() };
        self.commands[index].state = state.clone();
        Some(Update { index, id: 0, state })
    }

    fn set(&mut self, id: u64, state: CommandState) -> Option<Update> {
        let index = match self.by_id.get(&id) {
            Some(&i) => i,
            None => {
                let i = self.unanswered.pop_front()?;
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
}
