//! Which reply belongs to which line a client sent, and the state each command is in: sans-IO, shared by the
//! terminal client (to know when a script's commands are all done) and the HMI (to show every command's state).
//!
//! The gateway numbers every line it receives and answers lines in the order it read them, so the first reply
//! carrying an id the client has not seen is the answer to its oldest line still without an id. Later replies
//! with that id (STARTED, COMPLETED, ...) move the same command on.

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

/// The change one server line made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Update {
    pub index: usize,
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
