//! Client tags: a client may end any line with ` #<tag>` (1 to [`MAX_TAG_LEN`] letters, digits, `_` or `-`), and
//! every line the robot side sends about that command ends with the same ` #<tag>`. A client that tags its lines
//! pairs replies by tag instead of by order, so a quick answer may overtake a slow one (the gateway holds an
//! untagged command's first answer until the lines before it are answered; a tagged one goes out at once).
//!
//! The tag is the line's last word when that word begins with `#`; a last word beginning with `#` that is not a
//! valid tag makes the line a `SYNTAX` error, so a mistyped tag is never mistaken for an argument.

use std::fmt;

/// The longest tag, without its `#`.
pub const MAX_TAG_LEN: usize = 32;

/// A valid client tag, without its `#`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ClientTag(String);

impl ClientTag {
    /// A tag of 1 to [`MAX_TAG_LEN`] ASCII letters, digits, `_` or `-`.
    pub fn new(text: &str) -> Option<Self> {
        let valid = (1..=MAX_TAG_LEN).contains(&text.len())
            && text.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        valid.then(|| ClientTag(text.to_owned()))
    }

    /// The tag without its `#`.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for ClientTag {
    /// `#<tag>`, as on the wire.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// A last word that begins with `#` and is no tag.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("client tag {found:?} must be '#' and 1 to {max} letters, digits, '_' or '-'", max = MAX_TAG_LEN)]
pub struct BadTag {
    /// The word, with its `#` (lossy UTF-8).
    pub found: String,
}

/// Splits a client line (terminator optional) into the command and its tag: `b"STOP #s1"` is `(b"STOP", s1)`.
/// A line without a tag comes back whole (its terminator removed).
pub fn split_tag(line: &[u8]) -> Result<(&[u8], Option<ClientTag>), BadTag> {
    let line = trim_end(line);
    let Some(space) = line.iter().rposition(|b| *b == b' ' || *b == b'\t') else { return Ok((line, None)) };
    let word = &line[space + 1..];
    if word.first() != Some(&b'#') {
        return Ok((line, None));
    }
    let tag = std::str::from_utf8(&word[1..]).ok().and_then(ClientTag::new);
    match tag {
        Some(tag) => Ok((trim_end(&line[..space]), Some(tag))),
        None => Err(BadTag { found: String::from_utf8_lossy(word).into_owned() }),
    }
}

/// A robot-side line taken apart: its text, then the client tag and the robot time that may end it, in that
/// order (`OK COMMAND 5 QUEUED #m1 @1766400000.125`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplySuffixes<'a> {
    /// The line without them.
    pub text: &'a str,
    /// The client tag, without its `#`.
    pub tag: Option<&'a str>,
    /// The robot time, without its `@` (`SUBSCRIBE TIME`).
    pub time: Option<&'a str>,
}

/// Splits the robot time (` @<seconds>`) and the client tag (` #<tag>`) off a robot-side line. Only a valid tag
/// and a plain decimal time count.
pub fn split_reply_suffixes(line: &str) -> ReplySuffixes<'_> {
    let line = line.trim_end_matches(['\r', '\n']);
    let (line, time) = match line.rsplit_once(' ') {
        Some((text, word)) => match word.strip_prefix('@').filter(|t| is_time(t)) {
            Some(time) => (text.trim_end_matches(' '), Some(time)),
            None => (line, None),
        },
        None => (line, None),
    };
    let (text, tag) = match line.rsplit_once(' ') {
        Some((text, word)) => match word.strip_prefix('#').filter(|t| ClientTag::new(t).is_some()) {
            Some(tag) => (text.trim_end_matches(' '), Some(tag)),
            None => (line, None),
        },
        None => (line, None),
    };
    ReplySuffixes { text, tag, time }
}

/// Splits a robot-side line into its text and the tag at its end, if any (a robot time after the tag is dropped):
/// `"OK COMMAND 5 QUEUED #m1"` is `("OK COMMAND 5 QUEUED", Some("m1"))`. Only a valid tag counts.
pub fn split_reply_tag(line: &str) -> (&str, Option<&str>) {
    let s = split_reply_suffixes(line);
    (s.text, s.tag)
}

/// `1766400000.125`: digits, one dot, digits.
fn is_time(text: &str) -> bool {
    let (whole, frac) = text.split_once('.').unwrap_or((text, "0"));
    !whole.is_empty() && !frac.is_empty() && whole.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit())
}

fn trim_end(line: &[u8]) -> &[u8] {
    let end = line.iter().rposition(|b| !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
    &line[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(line: &str) -> Result<(String, Option<String>), BadTag> {
        split_tag(line.as_bytes()).map(|(body, tag)| (String::from_utf8_lossy(body).into_owned(), tag.map(|t| t.0)))
    }

    #[test]
    fn the_last_word_after_a_hash_is_the_tag() {
        assert_eq!(split("STOP #s1\r\n"), Ok(("STOP".into(), Some("s1".into()))));
        assert_eq!(split("MOVE WALKING FORWARD 3 STEPS   #walk_3-a  "), Ok(("MOVE WALKING FORWARD 3 STEPS".into(), Some("walk_3-a".into()))));
        assert_eq!(split("QUERY POSITION"), Ok(("QUERY POSITION".into(), None)));
        // A word of its own only: `#` inside a word or a line that is only a tag is no tag.
        assert_eq!(split("SET name a#b"), Ok(("SET name a#b".into(), None)));
        assert_eq!(split("#x"), Ok(("#x".into(), None)));
        assert_eq!(split(&format!("STOP #{}", "a".repeat(32))).map(|(_, t)| t.map(|t| t.len())), Ok(Some(32)));
    }

    #[test]
    fn a_hash_word_that_is_no_tag_is_an_error_not_an_argument() {
        for bad in ["STOP #", "STOP #a.b", "STOP #é", &format!("STOP #{}", "a".repeat(33)), "STOP #a#b"] {
            let e = split(bad).expect_err(bad);
            assert!(e.to_string().starts_with("client tag \"#"), "{e}");
        }
    }

    #[test]
    fn reply_tags_are_split_off_the_end() {
        assert_eq!(split_reply_tag("OK COMMAND 5 QUEUED #m1\r\n"), ("OK COMMAND 5 QUEUED", Some("m1")));
        assert_eq!(split_reply_tag("OK COMMAND 5 QUEUED"), ("OK COMMAND 5 QUEUED", None));
        // A quoted word is no tag.
        assert_eq!(split_reply_tag("KO COMMAND 5 SYNTAX found \"#x\""), ("KO COMMAND 5 SYNTAX found \"#x\"", None));
        assert_eq!(ClientTag::new("t1").map(|t| t.to_string()), Some("#t1".into()));
    }

    #[test]
    fn the_robot_time_comes_after_the_tag() {
        let s = split_reply_suffixes("OK COMMAND 5 QUEUED #m1 @1766400000.125\n");
        assert_eq!((s.text, s.tag, s.time), ("OK COMMAND 5 QUEUED", Some("m1"), Some("1766400000.125")));
        let s = split_reply_suffixes("NOTIFY LINK UP 3.000 3.000 0 0 @12.500");
        assert_eq!((s.text, s.tag, s.time), ("NOTIFY LINK UP 3.000 3.000 0 0", None, Some("12.500")));
        assert_eq!(split_reply_tag("OK COMMAND 5 QUEUED #m1 @3.5"), ("OK COMMAND 5 QUEUED", Some("m1")));
        // An @ word that is no time stays text.
        assert_eq!(split_reply_suffixes("KO COMMAND 5 SYNTAX at @home").time, None);
    }
}
