//! Property tests: the parser and framer never panic, and every line gets exactly one result.

use proptest::prelude::*;
use rcp_protocol::{parse_line, parse_str, FrameEvent, LineFramer, MAX_LINE_BYTES};

/// Lines built from protocol words, so the properties reach deep into the grammar and not only the first word.
fn wordy_line() -> impl Strategy<Value = String> {
    let word = prop_oneof![
        Just("MOVE"), Just("WALKING"), Just("TURNING"), Just("HEAD"), Just("FORWARD"), Just("LEFT"), Just("UP"),
        Just("STEPS"), Just("DEGREES"), Just("DIRECT"), Just("COMBINE"), Just("STOP"), Just("GOTO"), Just("GRAB"),
        Just("DROP"), Just("OBJECT("), Just(")"), Just("OBJECT(rock)"), Just("QUERY"), Just("PARAM"), Just("SENSOR"),
        Just("POSITION"), Just("SET"), Just("USE"), Just("STRATEGY"), Just("FOR"), Just("CONNECT"), Just("CONTROL"),
        Just("BEGIN"), Just("SUBSCRIBE"), Just("ALL"), Just("["), Just("]"), Just(","), Just("1"), Just("-2.5"),
        Just("0"), Just("1e9"), Just("nan"), Just("é"), Just("\t"),
    ];
    prop::collection::vec(word, 0..12).prop_map(|words| words.join(" "))
}

/// Short lines, and lines around the limit where the off-by-one mistakes live.
fn line_near_the_limit() -> impl Strategy<Value = String> {
    prop_oneof!["[ -~]{0,8}", "[ -~]{1020,1030}"]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes_parse_to_a_result(bytes in prop::collection::vec(any::<u8>(), 0..1100)) {
        let result = parse_line(&bytes);
        if let Err(e) = &result {
            // Every error has a printable reason and a code.
            prop_assert!(!e.to_string().is_empty());
            let _ = e.code();
        }
    }

    #[test]
    fn protocol_words_parse_to_a_result(line in wordy_line()) {
        let result = parse_str(&line);
        prop_assert_eq!(result.clone(), parse_line(line.as_bytes()));
        // Keywords ignore case, and the only name among the words is already lower case.
        let lower = parse_str(&line.to_ascii_lowercase());
        prop_assert_eq!(result.is_ok(), lower.is_ok(), "{:?} and its lower-case form differ", line);
    }

    #[test]
    fn framer_yields_one_event_per_line(lines in prop::collection::vec(line_near_the_limit(), 0..12), chunk in 1usize..300, crlf: bool) {
        let terminator = if crlf { "\r\n" } else { "\n" };
        let stream: String = lines.iter().map(|l| format!("{l}{terminator}")).collect();
        let mut framer = LineFramer::new(MAX_LINE_BYTES);
        let mut events = Vec::new();
        for piece in stream.as_bytes().chunks(chunk) {
            framer.push(piece);
            while let Some(event) = framer.next_event() {
                events.push(event);
            }
            prop_assert!(framer.buffered() <= MAX_LINE_BYTES + 1);
        }
        prop_assert_eq!(framer.finish(), None);
        prop_assert_eq!(events.len(), lines.len());
        for (line, event) in lines.iter().zip(&events) {
            if line.len() > MAX_LINE_BYTES {
                prop_assert!(matches!(event, FrameEvent::Overlong { .. }), "line of {} bytes", line.len());
            } else {
                prop_assert_eq!(event, &FrameEvent::Line(line.as_bytes().to_vec()));
            }
        }
    }
}
