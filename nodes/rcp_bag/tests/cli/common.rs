//! Shared helpers of the binary tests: a small finished bag and running the binary.
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use rcp_bagfile::{BagWriter, Durability, History, QosProfile, Reliability, TopicSpec, WriterOptions};

/// Log time of the first message: a fixed date, so the bag reads the same on every run.
pub(crate) const T0_NS: u64 = 1_760_000_000_000_000_000;

/// std_msgs/msg/String in little-endian CDR, encapsulation header included.
pub(crate) fn cdr_string(s: &str) -> Vec<u8> {
    let mut v = vec![0x00, 0x01, 0x00, 0x00];
    v.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
    v.extend_from_slice(s.as_bytes());
    v.push(0);
    while v.len() % 4 != 0 {
        v.push(0);
    }
    v
}

pub(crate) fn string_topic(name: &str, durability: Durability, history: History) -> TopicSpec {
    TopicSpec {
        name: name.to_string(),
        type_name: "std_msgs/msg/String".to_string(),
        offered_qos: vec![QosProfile { reliability: Reliability::Reliable, durability, history }],
        type_hash: None,
        schema_text: Some("string data\n".to_string()),
    }
}

/// Writes `n` messages on /chatter, 1 ms apart, into `<parent>/bag` and returns the bag directory.
pub(crate) fn chatter_bag(parent: &Path, n: u64) -> PathBuf {
    let dir = parent.join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("bag created");
    let chatter = w.add_topic(string_topic("/chatter", Durability::Volatile, History::Unknown)).expect("topic added");
    for i in 0..n {
        let t = T0_NS + 1_000_000 * i;
        w.write(chatter, t, t, &cdr_string(&format!("hello {i}"))).expect("message written");
    }
    w.finish().expect("bag finished");
    dir
}

/// The binary under test with `args`, stdin closed.
pub(crate) fn rcp_bag(args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rcp_bag"));
    cmd.args(args).stdin(Stdio::null()).env("RUST_LOG", "warn");
    cmd
}

/// Runs `cmd` to its end with stdout (and stderr too, with `close_stderr`) going into a pipe
/// whose reading end is already closed, so that every write there fails with EPIPE, as it does
/// for `rcp_bag info BAG | head -1` once `head` has left. Returns the output (stderr captured
/// unless closed).
pub(crate) fn run_into_closed_pipe(mut cmd: Command, close_stderr: bool) -> Output {
    let (reader, writer) = std::io::pipe().expect("pipe created");
    // Closed before the child starts: its very first write already finds no reader.
    drop(reader);
    if close_stderr {
        cmd.stderr(writer.try_clone().expect("pipe end cloned"));
    } else {
        cmd.stderr(Stdio::piped());
    }
    cmd.stdout(writer);
    cmd.spawn().expect("rcp_bag started").wait_with_output().expect("rcp_bag ran")
}
