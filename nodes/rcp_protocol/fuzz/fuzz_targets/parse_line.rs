//! Fuzz target: any bytes through the framer and the parser give one result per line and never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rcp_protocol::{parse_line, FrameEvent, LineFramer, MAX_LINE_BYTES};

fuzz_target!(|data: &[u8]| {
    let _ = parse_line(data);
    let mut framer = LineFramer::new(MAX_LINE_BYTES);
    // Feed in uneven pieces so splits land everywhere.
    for piece in data.chunks(7) {
        framer.push(piece);
        while let Some(event) = framer.next_event() {
            if let FrameEvent::Line(line) = event {
                assert!(line.len() <= MAX_LINE_BYTES);
                if let Err(e) = parse_line(&line) {
                    let _ = (e.code(), e.to_string());
                }
            }
        }
        assert!(framer.buffered() <= MAX_LINE_BYTES + 1);
    }
});
