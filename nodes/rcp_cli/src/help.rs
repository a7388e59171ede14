//! The console's `help` and `help <COMMAND>`, written from the protocol's own grammar table
//! (`rcp_protocol::grammar::FORMS`), so the help lists exactly what the parser accepts.

use rcp_protocol::grammar::{forms_named, Answers, Form, FORMS};

/// What the console does itself rather than send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConsoleLine {
    /// `help`, `help <words>`, `?`, `/help`: the words after it.
    Help(Vec<String>),
    /// `/quit`, `/exit`.
    Quit,
    /// Anything else goes to the gateway.
    Send,
}

/// Reads a typed line: RCP has no `help` command, so the word is free for the console.
pub fn console_line(line: &str) -> ConsoleLine {
    let mut words = line.split_ascii_whitespace();
    match words.next() {
        Some(w) if w.eq_ignore_ascii_case("help") || w == "?" || w == "/help" => ConsoleLine::Help(words.map(str::to_owned).collect()),
        Some("/quit" | "/exit") if words.next().is_none() => ConsoleLine::Quit,
        _ => ConsoleLine::Send,
    }
}

const SYNTAX_WIDTH: usize = 46;

fn answers(form: &Form) -> &'static str {
    match form.answers {
        Answers::Immediate => "answered at once: OK COMMAND <id> COMPLETED [<result>], or KO COMMAND <id> <CODE> <text>",
        Answers::Motion => "a motion: OK COMMAND <id> QUEUED, STARTED, then COMPLETED, KO or INTERRUPTEDBY <stop_id>",
        Answers::AsInner => "answered as the command it carries (a motion given so skips QUEUED)",
    }
}

/// The help text for `help <words>`: every form, one line each, for no words; the forms the words name, with
/// how each is answered and an example, otherwise.
pub fn help(words: &[String]) -> String {
    let mut out = String::new();
    if words.is_empty() {
        out.push_str("RCP commands (keywords in any case; `help <COMMAND>` for one, e.g. `help GRAB`):\n");
        for form in FORMS {
            out.push_str(&format!("  {:<SYNTAX_WIDTH$} {}\n", form.to_string(), form.summary));
        }
        out.push_str(
            "Console: Tab completes keywords, object ids and strategies heard so far; Up/Down: history; \
             /quit or Ctrl-D: leave. The whole protocol: docs/rcp-protocol.md\n",
        );
        return out;
    }
    let words: Vec<&str> = words.iter().map(String::as_str).collect();
    let forms = forms_named(&words);
    if forms.is_empty() {
        out.push_str(&format!("no RCP command {}; `help` lists them all\n", words.join(" ").to_ascii_uppercase()));
        return out;
    }
    for form in forms {
        out.push_str(&format!("{form}\n  {}\n  {}\n  e.g. {}\n", form.summary, answers(form), form.example));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(w: &[&str]) -> Vec<String> {
        w.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_console_keeps_help_and_quit_and_sends_the_rest() {
        assert_eq!(console_line("help"), ConsoleLine::Help(vec![]));
        assert_eq!(console_line("  HELP move walking"), ConsoleLine::Help(words(&["move", "walking"])));
        assert_eq!(console_line("?"), ConsoleLine::Help(vec![]));
        assert_eq!(console_line("/help GRAB"), ConsoleLine::Help(words(&["GRAB"])));
        assert_eq!(console_line("/quit"), ConsoleLine::Quit);
        assert_eq!(console_line("/exit"), ConsoleLine::Quit);
        assert_eq!(console_line("QUERY POSITION"), ConsoleLine::Send);
        assert_eq!(console_line("helpful"), ConsoleLine::Send);
    }

    #[test]
    fn help_lists_every_form_of_the_grammar_table() {
        let text = help(&[]);
        for form in FORMS {
            let line = text.lines().find(|l| l.trim_start().starts_with(&form.to_string()) && l.contains(form.summary));
            assert!(line.is_some(), "{form} missing from\n{text}");
        }
        assert_eq!(text.lines().count(), FORMS.len() + 2, "{text}");
    }

    #[test]
    fn help_of_a_command_shows_its_forms_answers_and_an_example() {
        let text = help(&words(&["goto"]));
        let guard = " [UNTIL DETECTED|LOST OBJECT(<id>)]\n";
        assert!(text.contains(&format!("GOTO OBJECT(<id>){guard}")) && text.contains(&format!("GOTO <x> <y>{guard}")), "{text}");
        assert!(text.contains("a motion: OK COMMAND <id> QUEUED") && text.contains("e.g. GOTO OBJECT(antenna)"), "{text}");
        let text = help(&words(&["use", "strategy"]));
        assert!(text.starts_with("USE STRATEGY FOR <cmd_id> <strategy>\n") && text.contains("answered at once"), "{text}");
        assert_eq!(help(&words(&["MOVE"])).matches("e.g. MOVE").count(), 3);
        assert_eq!(help(&words(&["fly"])), "no RCP command FLY; `help` lists them all\n");
    }
}
