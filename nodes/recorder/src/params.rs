//! The recorder's ROS 2 parameters (`recorder:` section of config/params.yaml) and what they turn into:
//! the topic selection, the bag writer's options and the output folder.

use std::path::{Path, PathBuf};

use rcp_bagfile::{ChunkCompression, WriterOptions};
use rcp_common::params::{NodeParams, ParamError};
use serde::{Deserialize, Serialize};

use crate::select::{SelectError, TopicSelection};

/// Selection parameters apply to topics discovered after a change; the others are read at start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderParams {
    /// Where bags go (`<output_dir>/<UTC start>/`). A relative path is taken from the checkout root (the
    /// parent of the scenario file's folder), or the working directory when no scenario file is used.
    pub output_dir: String,
    /// Record only these topics (exact ROS names); empty: every topic.
    pub topics: Vec<String>,
    /// Record only topics whose name matches this regex; empty: every topic.
    pub include_regex: String,
    /// Never record these topics (exact ROS names).
    pub exclude_topics: Vec<String>,
    /// Never record topics whose name matches this regex; empty: exclude nothing.
    pub exclude_regex: String,
    /// History depth of every reader (discovery does not carry the writer's): how many samples may wait
    /// in a reader before the oldest is overwritten.
    pub reader_depth: i64,
    /// How often discovery is looked at for new topics and publishers.
    pub discovery_period_s: f64,
    /// Samples waiting between the readers and the file writer; a full queue slows the readers down.
    pub queue_capacity: i64,
    /// Start a new file once the current one holds this many bytes (0: never by size). On by default, so
    /// that a long run is many files and damage to one (or a file a crash left open) costs only that one.
    pub split_max_bytes: i64,
    /// Start a new file once the current one spans this many seconds (0: never by duration).
    pub split_max_duration_s: f64,
    /// Uncompressed bytes per MCAP chunk before it is closed.
    pub chunk_size_bytes: i64,
    /// The longest time a message may sit in an unflushed chunk: what a hard kill can lose (at most 1 s).
    pub flush_interval_s: f64,
    /// The longest time a closed chunk may wait before it is synced to the disk (`sync_data`); 0: after
    /// every chunk. What a power cut or kernel crash can lose, plus the open chunk.
    pub fsync_interval_s: f64,
    /// Chunk compression: `zstd`, `lz4` or `none`.
    pub compression: String,
}

/// Files are split at 512 MiB or 10 minutes, whichever comes first, unless configured otherwise.
pub const DEFAULT_SPLIT_MAX_BYTES: i64 = 512 * 1024 * 1024;
pub const DEFAULT_SPLIT_MAX_DURATION_S: f64 = 600.0;

impl Default for RecorderParams {
    fn default() -> Self {
        Self {
            output_dir: "bags".into(),
            topics: Vec::new(),
            include_regex: String::new(),
            exclude_topics: Vec::new(),
            exclude_regex: String::new(),
            reader_depth: 1000,
            discovery_period_s: 0.25,
            queue_capacity: 20_000,
            split_max_bytes: DEFAULT_SPLIT_MAX_BYTES,
            split_max_duration_s: DEFAULT_SPLIT_MAX_DURATION_S,
            chunk_size_bytes: 1024 * 1024,
            flush_interval_s: 1.0,
            fsync_interval_s: 1.0,
            compression: "zstd".into(),
        }
    }
}

impl NodeParams for RecorderParams {
    fn validate(&self) -> Result<(), ParamError> {
        let invalid = |name: &str, reason: String| ParamError::Invalid { name: name.into(), reason };
        if self.output_dir.trim().is_empty() {
            return Err(invalid("output_dir", "must name a folder".into()));
        }
        self.selection().map_err(|e| match e {
            SelectError::BadRegex { parameter, .. } => invalid(parameter, e.to_string()),
        })?;
        ParamError::check_range("reader_depth", self.reader_depth as f64, 1.0, 100_000.0)?;
        ParamError::check_range("discovery_period_s", self.discovery_period_s, 0.01, 10.0)?;
        ParamError::check_range("queue_capacity", self.queue_capacity as f64, 16.0, 10_000_000.0)?;
        ParamError::check_range("split_max_bytes", self.split_max_bytes as f64, 0.0, 1e15)?;
        ParamError::check_range("split_max_duration_s", self.split_max_duration_s, 0.0, 1e9)?;
        ParamError::check_range("chunk_size_bytes", self.chunk_size_bytes as f64, 1024.0, 1e9)?;
        ParamError::check_range("flush_interval_s", self.flush_interval_s, 0.01, 1.0)?;
        ParamError::check_range("fsync_interval_s", self.fsync_interval_s, 0.0, 3600.0)?;
        self.chunk_compression()?;
        Ok(())
    }
}

impl RecorderParams {
    /// The topic filter these parameters describe.
    pub fn selection(&self) -> Result<TopicSelection, SelectError> {
        TopicSelection::new(&self.topics, &self.include_regex, &self.exclude_topics, &self.exclude_regex)
    }

    pub fn chunk_compression(&self) -> Result<ChunkCompression, ParamError> {
        match self.compression.to_ascii_lowercase().as_str() {
            "zstd" => Ok(ChunkCompression::Zstd),
            "lz4" => Ok(ChunkCompression::Lz4),
            "none" | "" => Ok(ChunkCompression::None),
            other => Err(ParamError::Invalid {
                name: "compression".into(),
                reason: format!("`{other}` is not one of zstd, lz4, none"),
            }),
        }
    }

    /// The bag writer's options. `ros_distro` goes into metadata.yaml.
    pub fn writer_options(&self, ros_distro: &str) -> Result<WriterOptions, ParamError> {
        let positive = |v: i64| u64::try_from(v).ok().filter(|v| *v > 0);
        Ok(WriterOptions {
            split_max_bytes: positive(self.split_max_bytes),
            split_max_duration_ns: (self.split_max_duration_s > 0.0).then_some((self.split_max_duration_s * 1e9) as u64),
            chunk_size_bytes: positive(self.chunk_size_bytes).unwrap_or(1024 * 1024),
            flush_interval_ns: (self.flush_interval_s.clamp(0.01, 1.0) * 1e9) as u64,
            fsync_interval_ns: (self.fsync_interval_s.clamp(0.0, 3600.0) * 1e9) as u64,
            compression: self.chunk_compression()?,
            ros_distro: ros_distro.to_owned(),
            ..WriterOptions::default()
        })
    }

    /// The folder bags go into: `output_dir` as is when absolute, else under `base`.
    pub fn output_path(&self, base: &Path) -> PathBuf {
        let p = Path::new(self.output_dir.trim());
        if p.is_absolute() {
            p.to_owned()
        } else {
            base.join(p)
        }
    }
}

/// The folder relative output paths start from: the parent of the scenario file's folder (the checkout
/// root for `config/lunar.yaml`), whatever the working directory, so the launcher and a node started
/// by hand write to the same `bags/`. Without a scenario file: the working directory.
pub fn base_dir(scenario_path: Option<&Path>, cwd: &Path) -> PathBuf {
    let from_scenario = scenario_path.and_then(|s| {
        let s = if s.is_absolute() { s.to_owned() } else { cwd.join(s) };
        s.parent().and_then(Path::parent).map(Path::to_owned)
    });
    from_scenario.unwrap_or_else(|| cwd.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_record_everything_into_bags() {
        let p = RecorderParams::default();
        p.validate().expect("defaults valid");
        assert_eq!(p.output_path(Path::new("/repo")), Path::new("/repo/bags"));
        let sel = p.selection().expect("selection");
        assert!(sel.selects("/joint_states"));
        assert!(sel.selects("/rosout"));
        let w = p.writer_options("jazzy").expect("options");
        assert_eq!(w.flush_interval_ns, 1_000_000_000);
        assert_eq!(w.fsync_interval_ns, 1_000_000_000);
        assert_eq!(w.split_max_bytes, Some(512 * 1024 * 1024), "split on by default (issue 19)");
        assert_eq!(w.split_max_duration_ns, Some(600_000_000_000));
        let off = RecorderParams { split_max_bytes: 0, split_max_duration_s: 0.0, fsync_interval_s: 0.0, ..RecorderParams::default() };
        let w = off.writer_options("jazzy").expect("options");
        assert_eq!((w.split_max_bytes, w.split_max_duration_ns, w.fsync_interval_ns), (None, None, 0), "0 turns each off / syncs every chunk");
        assert_eq!(w.compression, ChunkCompression::Zstd);
    }

    #[test]
    fn splits_and_compression_come_from_the_parameters() {
        let p = RecorderParams {
            split_max_bytes: 5_000_000,
            split_max_duration_s: 60.0,
            compression: "LZ4".into(),
            ..RecorderParams::default()
        };
        let w = p.writer_options("kilted").expect("options");
        assert_eq!(w.split_max_bytes, Some(5_000_000));
        assert_eq!(w.split_max_duration_ns, Some(60_000_000_000));
        assert_eq!(w.compression, ChunkCompression::Lz4);
        assert_eq!(w.ros_distro, "kilted");
    }

    #[test]
    fn bad_values_are_refused_with_the_parameter_named() {
        let bad = [
            RecorderParams { flush_interval_s: 2.0, ..RecorderParams::default() },
            RecorderParams { fsync_interval_s: -1.0, ..RecorderParams::default() },
            RecorderParams { compression: "gzip".into(), ..RecorderParams::default() },
            RecorderParams { exclude_regex: "(".into(), ..RecorderParams::default() },
            RecorderParams { reader_depth: 0, ..RecorderParams::default() },
            RecorderParams { output_dir: " ".into(), ..RecorderParams::default() },
        ];
        let names = ["flush_interval_s", "fsync_interval_s", "compression", "exclude_regex", "reader_depth", "output_dir"];
        for (p, name) in bad.iter().zip(names) {
            let e = p.validate().expect_err(name).to_string();
            assert!(e.contains(name), "{e}");
        }
    }

    #[test]
    fn relative_output_goes_under_the_checkout_of_the_scenario() {
        let cwd = Path::new("/somewhere/else");
        assert_eq!(base_dir(Some(Path::new("/repo/config/lunar.yaml")), cwd), Path::new("/repo"));
        assert_eq!(base_dir(Some(Path::new("config/lunar.yaml")), cwd), Path::new("/somewhere/else"));
        assert_eq!(base_dir(Some(Path::new("../r/config/x.yaml")), cwd), Path::new("/somewhere/else/../r"));
        assert_eq!(base_dir(None, cwd), cwd);
        let abs = RecorderParams { output_dir: "/data/bags".into(), ..RecorderParams::default() };
        assert_eq!(abs.output_path(Path::new("/repo")), Path::new("/data/bags"));
    }

    #[test]
    fn the_shipped_params_file_section_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/params.yaml");
        let file = rcp_common::ParamsFile::load(&path).expect("config/params.yaml");
        let (p, _) = file.resolve::<RecorderParams>(crate::NODE_NAME).expect("recorder section");
        p.validate().expect("valid");
    }
}
