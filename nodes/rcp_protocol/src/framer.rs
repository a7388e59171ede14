//! Sans-IO line framing: bytes in, complete lines or `Overlong` events out, with memory bounded by the line limit.

/// What the framer found in the bytes pushed so far.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameEvent {
    /// One line without its LF or CRLF.
    Line(Vec<u8>),
    /// A line went over the limit. It is reported once, as soon as the limit is passed, and the framer then
    /// discards everything up to and including its newline.
    Overlong {
        /// Bytes of the line seen when it was reported (more may follow and be discarded).
        len: usize,
    },
}

/// Splits a byte stream into lines of at most `max_line_bytes` content bytes (LF or CRLF not counted).
///
/// Call [`push`](Self::push) with what the socket gave, then [`next_event`](Self::next_event) until it returns
/// `None`; the buffer then holds at most one partial line of at most `max_line_bytes + 1` bytes.
#[derive(Debug, Clone)]
pub struct LineFramer {
    buf: Vec<u8>,
    /// Bytes of `buf` known to hold no LF, so a slow trickle is not rescanned from the start each time.
    scanned: usize,
    max_line_bytes: usize,
    discarding: bool,
}

impl LineFramer {
    /// A framer for lines of at most `max_line_bytes` content bytes.
    pub fn new(max_line_bytes: usize) -> Self {
        LineFramer { buf: Vec::new(), scanned: 0, max_line_bytes, discarding: false }
    }

    /// Appends bytes read from the peer.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete line or overlong report, if the bytes pushed so far hold one.
    pub fn next_event(&mut self) -> Option<FrameEvent> {
        loop {
            if self.discarding {
                match self.buf.iter().position(|&b| b == b'\n') {
                    Some(newline) => {
                        self.buf.drain(..=newline);
                        self.discarding = false;
                        continue;
                    }
                    None => {
                        self.buf.clear();
                        return None;
                    }
                }
            }
            if let Some(offset) = self.buf[self.scanned..].iter().position(|&b| b == b'\n') {
                let newline = self.scanned + offset;
                let mut line: Vec<u8> = self.buf.drain(..=newline).collect();
                self.scanned = 0;
                line.pop();
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                if line.len() > self.max_line_bytes {
                    return Some(FrameEvent::Overlong { len: line.len() });
                }
                return Some(FrameEvent::Line(line));
            }
            self.scanned = self.buf.len();
            // A trailing CR may be the first half of a CRLF, so it does not count against the limit yet.
            let content = self.buf.len() - usize::from(self.buf.last() == Some(&b'\r'));
            if content > self.max_line_bytes {
                let len = self.buf.len();
                self.buf.clear();
                self.scanned = 0;
                self.discarding = true;
                return Some(FrameEvent::Overlong { len });
            }
            return None;
        }
    }

    /// At end of stream: the last line when it had no newline (an overlong rest was already reported).
    pub fn finish(&mut self) -> Option<FrameEvent> {
        self.scanned = 0;
        if self.discarding || self.buf.is_empty() {
            self.buf.clear();
            self.discarding = false;
            return None;
        }
        let mut line = std::mem::take(&mut self.buf);
        if line.last() == Some(&b'\r') {
            line.pop();
        }
        Some(FrameEvent::Line(line))
    }

    /// Bytes currently buffered; stays at most `max_line_bytes + 1` after [`next_event`](Self::next_event)
    /// returned `None`.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(framer: &mut LineFramer) -> Vec<FrameEvent> {
        std::iter::from_fn(|| framer.next_event()).collect()
    }

    fn line(text: &str) -> FrameEvent {
        FrameEvent::Line(text.as_bytes().to_vec())
    }

    #[test]
    fn splits_lf_and_crlf_lines() {
        let mut f = LineFramer::new(16);
        f.push(b"STOP\nQUERY POSITION\r\nCON");
        assert_eq!(drain(&mut f), vec![line("STOP"), line("QUERY POSITION")]);
        f.push(b"TROL BEGIN\r");
        assert_eq!(drain(&mut f), vec![]);
        f.push(b"\n");
        assert_eq!(drain(&mut f), vec![line("CONTROL BEGIN")]);
        assert_eq!(f.buffered(), 0);
    }

    #[test]
    fn byte_by_byte_gives_the_same_lines() {
        let input = b"A\r\nBB\n\nCCC\r\n";
        let mut f = LineFramer::new(8);
        let mut events = Vec::new();
        for b in input {
            f.push(&[*b]);
            events.extend(drain(&mut f));
        }
        assert_eq!(events, vec![line("A"), line("BB"), line(""), line("CCC")]);
    }

    #[test]
    fn limit_is_inclusive_and_crlf_does_not_count() {
        let mut f = LineFramer::new(4);
        f.push(b"abcd\r\nabcd\nabcde\n");
        assert_eq!(drain(&mut f), vec![line("abcd"), line("abcd"), FrameEvent::Overlong { len: 5 }]);
        // Split between CR and LF exactly at the limit.
        f.push(b"abcd\r");
        assert_eq!(drain(&mut f), vec![]);
        f.push(b"\n");
        assert_eq!(drain(&mut f), vec![line("abcd")]);
    }

    #[test]
    fn overlong_is_reported_early_and_discarded_up_to_the_newline() {
        let mut f = LineFramer::new(4);
        f.push(b"abcdef");
        assert_eq!(drain(&mut f), vec![FrameEvent::Overlong { len: 6 }]);
        assert_eq!(f.buffered(), 0);
        for _ in 0..1000 {
            f.push(b"xxxxxxxxxx");
            assert_eq!(drain(&mut f), vec![]);
            assert_eq!(f.buffered(), 0, "a discarded line must not be kept");
        }
        f.push(b"yy\nSTOP\n");
        assert_eq!(drain(&mut f), vec![line("STOP")]);
    }

    #[test]
    fn finish_returns_an_unterminated_last_line() {
        let mut f = LineFramer::new(8);
        f.push(b"STOP\nQUERY");
        assert_eq!(drain(&mut f), vec![line("STOP")]);
        assert_eq!(f.finish(), Some(line("QUERY")));
        assert_eq!(f.finish(), None);
        f.push(b"0123456789");
        assert_eq!(drain(&mut f), vec![FrameEvent::Overlong { len: 10 }]);
        assert_eq!(f.finish(), None);
    }
}
