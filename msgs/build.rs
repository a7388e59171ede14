//! Embeds the interface definitions (.msg, .srv, .action) into the crate, so every type's definition
//! text comes from the files a ROS 2 build uses and is never typed twice.
//!
//! Output: `$OUT_DIR/definitions.rs` with `DEFINITIONS: &[(&str, &str)]`, sorted by type name.
//! Whole .msg files are embedded with `include_str!`; services and actions are split at their `---`
//! lines the way rosidl splits them (`<Name>_Request`, `_Response`, `_Goal`, `_Result`, `_Feedback`),
//! and each action also gets the `<Name>_FeedbackMessage` type its feedback topic carries.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

/// How the generated table gets one definition's text.
enum Text {
    File(PathBuf),
    Literal(String),
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let own_package = std::env::var("CARGO_PKG_NAME").expect("cargo sets CARGO_PKG_NAME");
    let mut entries: Vec<(String, Text)> = Vec::new();

    // Standard packages: std/<pkg>/msg/<Type>.msg, copied verbatim from the ROS distribution.
    let std_dir = manifest.join("std");
    println!("cargo:rerun-if-changed={}", std_dir.display());
    for pkg_dir in sorted_dir(&std_dir) {
        let pkg = file_name(&pkg_dir);
        let msg_dir = pkg_dir.join("msg");
        println!("cargo:rerun-if-changed={}", msg_dir.display());
        for file in files_with_ext(&msg_dir, "msg") {
            entries.push((format!("{pkg}/msg/{}", stem(&file)), Text::File(file)));
        }
    }

    let msg_dir = manifest.join("msg");
    println!("cargo:rerun-if-changed={}", msg_dir.display());
    for file in files_with_ext(&msg_dir, "msg") {
        entries.push((format!("{own_package}/msg/{}", stem(&file)), Text::File(file)));
    }

    let srv_dir = manifest.join("srv");
    println!("cargo:rerun-if-changed={}", srv_dir.display());
    for file in files_with_ext(&srv_dir, "srv") {
        let name = stem(&file);
        let parts = split_sections(&file, 2);
        for (suffix, text) in ["Request", "Response"].iter().zip(parts) {
            entries.push((format!("{own_package}/srv/{name}_{suffix}"), Text::Literal(text)));
        }
    }

    let action_dir = manifest.join("action");
    println!("cargo:rerun-if-changed={}", action_dir.display());
    for file in files_with_ext(&action_dir, "action") {
        let name = stem(&file);
        let parts = split_sections(&file, 3);
        for (suffix, text) in ["Goal", "Result", "Feedback"].iter().zip(parts) {
            entries.push((format!("{own_package}/action/{name}_{suffix}"), Text::Literal(text)));
        }
        // The message on `<action>/_action/feedback`, as rosidl generates it for every action. The
        // feedback field names its type in full (`pkg/action/Name_Feedback`), as rosbag2 writes it:
        // readers that hash the text (rosbags) must reach the action part, not a `pkg/msg/` type.
        entries.push((
            format!("{own_package}/action/{name}_FeedbackMessage"),
            Text::Literal(format!(
                "unique_identifier_msgs/UUID goal_id\n{own_package}/action/{name}_Feedback feedback\n"
            )),
        ));
    }

    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let mut out = String::from("/// (ROS type name, own definition text), sorted by type name.\n");
    out.push_str("pub(crate) static DEFINITIONS: &[(&str, &str)] = &[\n");
    for (name, text) in &entries {
        match text {
            Text::File(path) => {
                writeln!(out, "    ({name:?}, include_str!({:?})),", path.display().to_string()).expect("write to String")
            }
            Text::Literal(s) => writeln!(out, "    ({name:?}, {s:?}),").expect("write to String"),
        }
    }
    out.push_str("];\n");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out_dir.join("definitions.rs"), out).expect("OUT_DIR is writable");
}

/// Splits an interface file at lines that are exactly `---`, as rosidl does; the file must have
/// `count` sections. Each section's lines are joined with `\n` and end with one.
fn split_sections(file: &Path, count: usize) -> Vec<String> {
    let text = fs::read_to_string(file).unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
    let mut sections = vec![String::new()];
    for line in text.lines() {
        if line == "---" {
            sections.push(String::new());
        } else if let Some(current) = sections.last_mut() {
            current.push_str(line);
            current.push('\n');
        }
    }
    assert!(
        sections.len() == count,
        "{} has {} sections separated by `---`, expected {count}",
        file.display(),
        sections.len()
    );
    sections
}

fn sorted_dir(dir: &Path) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .collect();
    paths.sort();
    paths
}

fn files_with_ext(dir: &Path, ext: &str) -> Vec<PathBuf> {
    sorted_dir(dir).into_iter().filter(|p| p.extension().is_some_and(|e| e == ext)).collect()
}

fn file_name(path: &Path) -> String {
    path.file_name().expect("path has a file name").to_string_lossy().into_owned()
}

fn stem(path: &Path) -> String {
    path.file_stem().expect("path has a file stem").to_string_lossy().into_owned()
}
