//! Reading robot-side lines back: for clients (terminal, HMI), the benchmarks and round-trip tests.

use crate::code::KoCode;
use crate::command::CommandId;
use crate::encode::{Greeting, Refusal, Reply, ReplyBody, SelectStrategy};

/// One line the gateway sent.
#[derive(Debug, Clone, PartialEq)]
pub enum ServerLine {
    /// `OK RCP ...`.
    Greeting(Greeting),
    /// `KO RCP ...`.
    Refusal(Refusal),
    /// `OK COMMAND ...` / `KO COMMAND ...`.
    Reply(Reply),
    /// `SELECT STRATEGY FOR ...`.
    SelectStrategy(SelectStrategy),
    /// `NOTIFY <kind> <rest>`; kind is upper case (`OBJECT`, `CONTROL`, `LINK`, `PROGRESS`, `FAULT`, `SESSION`).
    Notify {
        /// The second word.
        kind: String,
        /// Everything after it.
        rest: String,
    },
}

/// The line is not one the gateway sends.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Does not begin like any server line.
    #[error("not a server line: {line:?}")]
    Unrecognised {
        /// The line.
        line: String,
    },
    /// Begins like one but a field is wrong.
    #[error("malformed {what} in {line:?}")]
    Malformed {
        /// The field.
        what: &'static str,
        /// The line.
        line: String,
    },
}

/// Reads one gateway line (terminator optional); a client tag at its end (` #<tag>`) is not part of any field:
/// [`crate::split_reply_tag`] gives it.
pub fn decode_server_line(line: &str) -> Result<ServerLine, DecodeError> {
    let (line, _tag) = crate::tag::split_reply_tag(line);
    let malformed = |what| DecodeError::Malformed { what, line: line.to_owned() };
    let (first, rest) = split_word(line);
    let (second, rest) = split_word(rest);
    match (first, second) {
        ("OK", "RCP") => {
            let (version, text) = split_word(rest);
            Ok(ServerLine::Greeting(Greeting { version: version.to_owned(), text: text.to_owned() }))
        }
        ("KO", "RCP") => {
            let (code, text) = split_word(rest);
            let code = code.parse::<KoCode>().map_err(|_| malformed("code"))?;
            Ok(ServerLine::Refusal(Refusal { code, text: text.to_owned() }))
        }
        ("OK", "COMMAND") | ("KO", "COMMAND") => {
            let (id, rest) = split_word(rest);
            let id = CommandId(id.parse().map_err(|_| malformed("command id"))?);
            let (word, rest) = split_word(rest);
            let body = match (first, word) {
                ("OK", "QUEUED") if rest.is_empty() => ReplyBody::Queued,
                ("OK", "STARTED") if rest.is_empty() => ReplyBody::Started,
                ("OK", "COMPLETED") => ReplyBody::Completed((!rest.is_empty()).then(|| rest.to_owned())),
                ("OK", "INTERRUPTEDBY") => {
                    ReplyBody::InterruptedBy(CommandId(rest.parse().map_err(|_| malformed("interrupting id"))?))
                }
                ("KO", code) => ReplyBody::Ko {
                    code: code.parse().map_err(|_| malformed("code"))?,
                    text: rest.to_owned(),
                },
                _ => return Err(malformed("reply state")),
            };
            Ok(ServerLine::Reply(Reply { id, body }))
        }
        ("SELECT", "STRATEGY") => {
            let (for_word, rest) = split_word(rest);
            if for_word != "FOR" {
                return Err(malformed("FOR"));
            }
            let (id, rest) = split_word(rest);
            let command = CommandId(id.parse().map_err(|_| malformed("command id"))?);
            let list = rest.strip_prefix('[').and_then(|r| r.strip_suffix(']')).ok_or_else(|| malformed("list"))?;
            let strategies =
                list.split(',').map(str::trim).filter(|s| !s.is_empty()).map(str::to_owned).collect();
            Ok(ServerLine::SelectStrategy(SelectStrategy { command, strategies }))
        }
        ("NOTIFY", kind) if !kind.is_empty() => {
            Ok(ServerLine::Notify { kind: kind.to_owned(), rest: rest.to_owned() })
        }
        _ => Err(DecodeError::Unrecognised { line: line.to_owned() }),
    }
}

fn split_word(text: &str) -> (&str, &str) {
    let text = text.trim_start_matches(' ');
    match text.find(' ') {
        Some(i) => (&text[..i], text[i + 1..].trim_start_matches(' ')),
        None => (text, ""),
    }
}
