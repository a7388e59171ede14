//! `metadata.yaml`, the rosbag2 bag description beside the MCAP files (also stored inside each file
//! as the `rosbag2` metadata record, key `serialized_metadata`).
//!
//! Not `deny_unknown_fields`: this is a foreign format whose versions add fields, and bags written by
//! `ros2 bag` must still open.
use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{io_err, BagError, Result};

/// File name of the bag description.
pub const METADATA_FILE: &str = "metadata.yaml";
/// The largest metadata.yaml read: a bag of thousands of topics and files has a few hundred KiB.
pub const MAX_METADATA_BYTES: u64 = 64 * 1024 * 1024;
/// The metadata.yaml version written (Jazzy and Kilted write 9; rosbags reads up to 9).
pub const METADATA_VERSION: u32 = 9;
/// Name and key of the MCAP metadata record holding the same YAML.
pub const ROSBAG2_RECORD: &str = "rosbag2";
pub const SERIALIZED_METADATA_KEY: &str = "serialized_metadata";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: SinceEpoch,
    pub message_count: u64,
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    #[serde(default)]
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileMetadata>,
    #[serde(default, deserialize_with = "null_as_empty")]
    pub custom_data: BTreeMap<String, String>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// YAML text (Jazzy on); older bags hold a list, which is re-rendered as text.
    #[serde(default, deserialize_with = "string_or_yaml")]
    pub offered_qos_profiles: String,
    #[serde(default)]
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileMetadata {
    pub path: String,
    pub starting_time: SinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

fn null_as_empty<'de, D: serde::Deserializer<'de>>(d: D) -> Result<BTreeMap<String, String>, D::Error> {
    Ok(Option::<BTreeMap<String, String>>::deserialize(d)?.unwrap_or_default())
}

fn string_or_yaml<'de, D: serde::Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let v = serde_yaml::Value::deserialize(d)?;
    Ok(match v {
        serde_yaml::Value::String(s) => s,
        serde_yaml::Value::Null => String::new(),
        other => serde_yaml::to_string(&other).map_err(serde::de::Error::custom)?,
    })
}

impl BagMetadata {
    /// The YAML text of metadata.yaml.
    pub fn to_yaml(&self) -> String {
        let file = MetadataFile {
            rosbag2_bagfile_information: self.clone(),
        };
        // Serialising plain structs of strings and integers cannot fail.
        serde_yaml::to_string(&file).unwrap_or_default()
    }

    pub fn from_yaml(text: &str, path: &Path) -> Result<Self> {
        serde_yaml::from_str::<MetadataFile>(text)
            .map(|f| f.rosbag2_bagfile_information)
            .map_err(|source| BagError::Metadata {
                path: path.to_path_buf(),
                source,
            })
    }

    /// Reads `dir/metadata.yaml`; one larger than [`MAX_METADATA_BYTES`] is refused before it is read.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(METADATA_FILE);
        let len = std::fs::metadata(&path).map_err(io_err(&path))?.len();
        if len > MAX_METADATA_BYTES {
            return Err(BagError::MetadataTooLarge { path, len, limit: MAX_METADATA_BYTES });
        }
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        Self::from_yaml(&text, &path)
    }

    /// Writes metadata.yaml durably and atomically (temporary file synced, renamed into place, the
    /// directory synced), so a crash or power cut leaves the old file or the new one, never half a file.
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::durable::write_atomic(&dir.join(METADATA_FILE), self.to_yaml().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_a_rosbag2_jazzy_metadata_file() {
        let text = r#"
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2000
  starting_time:
    nanoseconds_since_epoch: 1000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles: "- history: keep_last\n  depth: 10\n"
        type_description_hash: RIHS01_abc
      message_count: 3
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - b_0.mcap
  files:
    - path: b_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1000
      duration:
        nanoseconds: 2000
      message_count: 3
  custom_data: ~
  ros_distro: jazzy
"#;
        let m = BagMetadata::from_yaml(text, Path::new("x")).expect("valid metadata");
        assert_eq!(m.message_count, 3);
        assert_eq!(m.topics_with_message_count[0].topic_metadata.type_name, "std_msgs/msg/String");
        assert!(m.custom_data.is_empty());
        let again = BagMetadata::from_yaml(&m.to_yaml(), Path::new("x")).expect("round trip");
        assert_eq!(again, m);
    }

    #[test]
    fn humble_list_qos_is_kept_as_text() {
        let text = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  duration: {nanoseconds: 0}\n  starting_time: {nanoseconds_since_epoch: 0}\n  message_count: 0\n  topics_with_message_count:\n    - topic_metadata: {name: /a, type: std_msgs/msg/Empty, serialization_format: cdr, offered_qos_profiles: [{history: 1, depth: 3}]}\n      message_count: 0\n";
        let m = BagMetadata::from_yaml(text, Path::new("x")).expect("valid metadata");
        let q = &m.topics_with_message_count[0].topic_metadata.offered_qos_profiles;
        assert!(q.contains("depth: 3"), "{q}");
    }

    #[test]
    fn broken_yaml_is_a_typed_error() {
        assert!(matches!(
            BagMetadata::from_yaml("rosbag2_bagfile_information: [", Path::new("x")),
            Err(BagError::Metadata { .. })
        ));
    }
}
