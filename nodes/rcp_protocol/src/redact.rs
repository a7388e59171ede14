//! Keeping CONNECT secrets out of what is written down: [`redact`] is pure, shared by the gateway (its logs,
//! transcript and so bags) and the `rcp` client (its history and echo). Any line that looks like a CONNECT,
//! however typed (lowercase, extra blanks, a prefix such as `DIRECT`, a keyword mistyped by a letter or two, a
//! `RESUME <token>` or a ` #tag` suffix), comes back with everything after the profile replaced by
//! [`REDACTED`], the word `RESUME` and a trailing tag excepted.

use std::borrow::Cow;

/// What stands for a secret (and a resume token) wherever a line is written down.
pub const REDACTED: &str = "***";

/// `line` with the secret and resume token of a CONNECT replaced by [`REDACTED`]; other lines unchanged.
/// A redacted line has its words joined by single spaces. A CONNECT with one argument keeps it: by the
/// grammar it is the profile.
pub fn redact(line: &str) -> Cow<'_, str> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let Some(at) = words.iter().position(|w| is_connect_keyword(w)) else { return Cow::Borrowed(line) };
    let first_hidden = at + 2;
    if words.len() <= first_hidden {
        return Cow::Borrowed(line);
    }
    let last = words.len() - 1;
    let out: Vec<&str> = words
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let keep = i < first_hidden || w.eq_ignore_ascii_case("RESUME") || (i == last && w.starts_with('#') && w.len() > 1);
            if keep {
                *w
            } else {
                REDACTED
            }
        })
        .collect();
    Cow::Owned(out.join(" "))
}

/// `line` with the resume token of a CONNECT's answer (`OK COMMAND <id> COMPLETED SESSION <n> PROFILE <p> <role>
/// TOKEN <token> ...`, or its result alone, from `SESSION`) replaced by [`REDACTED`]: what the gateway writes
/// down of its own lines, and what a client shows. Other lines unchanged.
pub fn redact_token(line: &str) -> Cow<'_, str> {
    const MARK: &str = " TOKEN ";
    let answer = line.starts_with("SESSION ") || (line.starts_with("OK COMMAND ") && line.contains(" COMPLETED SESSION "));
    let Some(at) = line.find(MARK).filter(|_| answer) else { return Cow::Borrowed(line) };
    let start = at + MARK.len();
    let end = line[start..].find(' ').map_or(line.len(), |n| start + n);
    Cow::Owned(format!("{}{REDACTED}{}", &line[..start], &line[end..]))
}

/// `CONNECT` in any case, or a word at most two edits from it (`CONECT`, `CONNETC`, `CNNECT`): a mistyped
/// keyword still carries the secret after it. No other RCP keyword is that close (`CONTROL` is four away).
fn is_connect_keyword(word: &str) -> bool {
    const KEYWORD: &[u8] = b"CONNECT";
    let upper = word.to_ascii_uppercase();
    let w = upper.as_bytes();
    w.len().abs_diff(KEYWORD.len()) <= 2 && edit_distance(w, KEYWORD) <= 2
}

/// Optimal string alignment distance: insertions, deletions, substitutions and swaps of neighbours.
fn edit_distance(a: &[u8], b: &[u8]) -> usize {
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[i - 1][j] + 1).min(d[i][j - 1] + 1).min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = best;
        }
    }
    d[a.len()][b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_connect_answer_loses_its_token() {
        let token = "0123456789abcdef0123456789abcdef";
        for (sent, stored) in [
            (format!("OK COMMAND 2 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {token}"), "OK COMMAND 2 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN ***".to_owned()),
            (format!("OK COMMAND 9 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {token} RESUMED 4 #c"), "OK COMMAND 9 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN *** RESUMED 4 #c".to_owned()),
        ] {
            assert_eq!(redact_token(&sent), stored);
        }
        assert_eq!(redact_token(&format!("SESSION 1 PROFILE observer QUERY TOKEN {token}")), "SESSION 1 PROFILE observer QUERY TOKEN ***");
        for other in ["OK COMMAND 3 COMPLETED", "OK COMMAND 3 COMPLETED PARAM TOKEN 4", "NOTIFY LINK DOWN TOKEN ring", "KO COMMAND 4 SYNTAX TOKEN"] {
            assert!(matches!(redact_token(other), Cow::Borrowed(_)), "{other}");
        }
    }

    #[test]
    fn a_connect_line_loses_its_secret_whatever_its_shape() {
        for (typed, stored) in [
            ("CONNECT operator hoap3", "CONNECT operator ***"),
            ("connect operator hoap3", "connect operator ***"),
            ("  Connect \t operator    hoap3  ", "Connect operator ***"),
            ("CONNECT operator hoap3 RESUME 5f3a9c", "CONNECT operator *** RESUME ***"),
            ("connect observer resume 5f3a9c", "connect observer resume ***"),
            ("CONNECT operator hoap3 #mine", "CONNECT operator *** #mine"),
            ("CONNECT operator hoap3 extra words", "CONNECT operator *** *** ***"),
            ("CONNECT operator #notatag hoap3", "CONNECT operator *** ***"),
            ("DIRECT CONNECT operator hoap3", "DIRECT CONNECT operator ***"),
            ("CONECT operator hoap3", "CONECT operator ***"),
            ("CONNETC operator hoap3", "CONNETC operator ***"),
            ("CNNECT operator hoap3", "CNNECT operator ***"),
            ("CONNECTT operator hoap3", "CONNECTT operator ***"),
        ] {
            assert_eq!(redact(typed), stored, "{typed:?}");
            assert!(!redact(typed).contains("hoap3") && !redact(typed).contains("5f3a9c"), "{typed:?}");
        }
    }

    #[test]
    fn other_lines_are_kept_as_typed() {
        for line in [
            "CONNECT operator",
            "connect   observer",
            "CONNECT",
            "CONTROL BEGIN",
            "COMBINE MOVE WALKING FORWARD 2 STEPS",
            "QUERY PARAM walk.step_length_m",
            "GOTO OBJECT(connector)",
            "  MOVE HEAD UP 10 DEGREES ",
        ] {
            assert!(matches!(redact(line), Cow::Borrowed(l) if l == line), "{line:?} -> {:?}", redact(line));
        }
    }

    #[test]
    fn the_keyword_match_stops_two_edits_away() {
        assert_eq!(edit_distance(b"CONTROL", b"CONNECT"), 4);
        assert!(is_connect_keyword("connect"));
        assert!(is_connect_keyword("CONNEC"));
        assert!(!is_connect_keyword("CONTROL"));
        assert!(!is_connect_keyword("COMBINE"));
        assert!(!is_connect_keyword("CON"));
        assert!(!is_connect_keyword("DISCONNECT"), "three edits: the gateway answers it, nothing to hide");
    }
}
