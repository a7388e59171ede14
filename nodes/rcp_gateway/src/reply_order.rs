//! The order of a session's answers: the first answer to each line goes out in the order the lines came in.
//!
//! RCP gives each line its id in the answer (`OK COMMAND <id> ...`), so a client learns which id is which line
//! only from the order of first answers. Most answers are immediate, but some need a round trip to a node
//! (`QUERY PARAM`, `SET`, `POSITION`, a motion's `QUEUED` never does), and a quick answer must not overtake a
//! slow one. Later lines about a command already answered (`STARTED`, `COMPLETED`, progress) and notifications
//! go out at once; lines about a command whose first answer is held wait with it.

use std::collections::VecDeque;

use rcp_protocol::CommandId;

/// One session's answer order (sans-IO: the caller sends what [`ReplyOrder::deliver`] returns, in order).
#[derive(Debug, Default)]
pub struct ReplyOrder {
    /// Commands received and not yet answered, oldest first.
    waiting: VecDeque<CommandId>,
    /// Lines held back until the commands before theirs are answered.
    held: Vec<(CommandId, String)>,
}

impl ReplyOrder {
    /// A line came in and got `id`.
    pub fn received(&mut self, id: CommandId) {
        self.waiting.push_back(id);
    }

    /// A line to send about `command` (`None`: not about a command). Returns the lines that may go out now,
    /// in order: none while an earlier command is unanswered, then this one and every held line it frees.
    pub fn deliver(&mut self, command: Option<CommandId>, text: String) -> Vec<(Option<CommandId>, String)> {
        let Some(id) = command else { return vec![(None, text)] };
        if !self.waiting.contains(&id) {
            return vec![(Some(id), text)];
        }
        if self.waiting.front() != Some(&id) {
            self.held.push((id, text));
            return Vec::new();
        }
        self.waiting.pop_front();
        let mut out = vec![(Some(id), text)];
        out.extend(self.take_held(id));
        // Every command now at the front whose first answer is already held goes out with its held lines.
        while let Some(&front) = self.waiting.front() {
            if !self.held.iter().any(|(c, _)| *c == front) {
                break;
            }
            self.waiting.pop_front();
            out.extend(self.take_held(front));
        }
        out
    }

    /// Lines still held (for tests and diagnostics).
    pub fn held_len(&self) -> usize {
        self.held.len()
    }

    fn take_held(&mut self, id: CommandId) -> Vec<(Option<CommandId>, String)> {
        let (mine, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.held).into_iter().partition(|(c, _)| *c == id);
        self.held = rest;
        mine.into_iter().map(|(c, t)| (Some(c), t)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(lines: &[(Option<CommandId>, String)]) -> Vec<&str> {
        lines.iter().map(|(_, t)| t.as_str()).collect()
    }

    #[test]
    fn a_quick_answer_waits_for_a_slow_one_before_it() {
        let mut o = ReplyOrder::default();
        for i in 4..=7 {
            o.received(CommandId(i));
        }
        assert!(o.deliver(Some(CommandId(5)), "5 done".into()).is_empty());
        assert!(o.deliver(Some(CommandId(6)), "6 done".into()).is_empty());
        assert_eq!(ids(&o.deliver(Some(CommandId(4)), "4 done".into())), ["4 done", "5 done", "6 done"]);
        assert_eq!(ids(&o.deliver(Some(CommandId(7)), "7 done".into())), ["7 done"]);
        assert_eq!(o.held_len(), 0);
    }

    #[test]
    fn later_lines_of_a_held_command_wait_with_it_and_keep_their_order() {
        let mut o = ReplyOrder::default();
        o.received(CommandId(1));
        o.received(CommandId(2));
        assert!(o.deliver(Some(CommandId(2)), "2 QUEUED".into()).is_empty());
        assert!(o.deliver(Some(CommandId(2)), "2 STARTED".into()).is_empty());
        assert_eq!(ids(&o.deliver(None, "NOTIFY LINK UP".into())), ["NOTIFY LINK UP"]);
        assert_eq!(ids(&o.deliver(Some(CommandId(1)), "1 done".into())), ["1 done", "2 QUEUED", "2 STARTED"]);
        assert_eq!(ids(&o.deliver(Some(CommandId(2)), "2 COMPLETED".into())), ["2 COMPLETED"]);
    }

    #[test]
    fn answers_in_order_pass_straight_through() {
        let mut o = ReplyOrder::default();
        for i in 1..=3 {
            o.received(CommandId(i));
            assert_eq!(ids(&o.deliver(Some(CommandId(i)), format!("{i}"))), [format!("{i}").as_str()]);
        }
        // An id never received (the robot answering a closed session's motion, say) is not held.
        assert_eq!(o.deliver(Some(CommandId(99)), "x".into()).len(), 1);
    }
}
