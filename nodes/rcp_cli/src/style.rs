//! How a gateway line looks on the terminal: green OK, red KO, a bold question for the strategy choice and for
//! the robot's own `QUERY POSITION`, notifications in their own colour. Plain text when colour is off (not a terminal, `NO_COLOR`, `--no-colour`).

/// The kind of a gateway line, by its first two words (the protocol makes them enough).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    Ok,
    Ko,
    /// A question the robot asks: `SELECT STRATEGY FOR ...`, `QUERY POSITION <x> <y> <confidence>`.
    Select,
    Notify,
    Other,
}

pub fn classify(line: &str) -> LineKind {
    let mut words = line.split_ascii_whitespace();
    match (words.next(), words.next()) {
        (Some("OK"), Some("COMMAND" | "RCP")) => LineKind::Ok,
        (Some("KO"), _) => LineKind::Ko,
        (Some("SELECT"), Some("STRATEGY")) | (Some("QUERY"), Some("POSITION")) => LineKind::Select,
        (Some("NOTIFY"), _) => LineKind::Notify,
        _ => LineKind::Other,
    }
}

const GREEN: &str = "\x1b[32m";
const RED: &str = "\x1b[1;31m";
const MAGENTA: &str = "\x1b[1;35m";
const CYAN: &str = "\x1b[36m";
const RESET: &str = "\x1b[0m";

/// The line to print: coloured by its kind when `colour`, else as it came.
pub fn render(line: &str, colour: bool) -> String {
    if !colour {
        return line.to_owned();
    }
    let start = match classify(line) {
        LineKind::Ok => GREEN,
        LineKind::Ko => RED,
        LineKind::Select => MAGENTA,
        LineKind::Notify => CYAN,
        LineKind::Other => return line.to_owned(),
    };
    format!("{start}{line}{RESET}")
}

/// Removes anything that could move the cursor or change the terminal (a gateway line is text, but a wrong
/// peer could send escape sequences).
pub fn sanitise(line: &str) -> String {
    line.chars().map(|c| if c.is_control() { '\u{fffd}' } else { c }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_coloured_by_their_first_words() {
        assert_eq!(classify("OK COMMAND 3 QUEUED"), LineKind::Ok);
        assert_eq!(classify("OK RCP 1.0 rcp_gateway ready"), LineKind::Ok);
        assert_eq!(classify("KO COMMAND 4 SYNTAX missing"), LineKind::Ko);
        assert_eq!(classify("KO LINK DOWN"), LineKind::Ko);
        assert_eq!(classify("SELECT STRATEGY FOR 5 [a, b]"), LineKind::Select);
        assert_eq!(classify("QUERY POSITION 3.921 0.112 0.480"), LineKind::Select, "the robot asks");
        assert_eq!(classify("NOTIFY LINK DOWN outage"), LineKind::Notify);
        assert_eq!(classify("hello"), LineKind::Other);
        assert_eq!(render("OK COMMAND 3 QUEUED", true), "\x1b[32mOK COMMAND 3 QUEUED\x1b[0m");
        assert_eq!(render("KO COMMAND 4 SYNTAX x", true), "\x1b[1;31mKO COMMAND 4 SYNTAX x\x1b[0m");
        assert_eq!(render("KO COMMAND 4 SYNTAX x", false), "KO COMMAND 4 SYNTAX x");
        assert_eq!(sanitise("OK\x1b[2J x\t"), "OK\u{fffd}[2J x\u{fffd}");
    }
}
