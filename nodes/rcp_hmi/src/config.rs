//! The HMI's config file (`config/hmi.yaml`): where it serves the page, the two gateway addresses the page may
//! choose between, which origins may open its WebSocket, where its access token and the operator secret come
//! from, and its limits. Strict: an unknown key is an error. The built-in defaults are exactly the shipped file.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Why the config was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("{field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HmiSettings {
    /// Where the page is served; `--listen` overrides it.
    pub listen: SocketAddr,
    /// The relay's delayed RCP port, the page's default; `--rcp` overrides it.
    pub gateway: String,
    /// The gateway's own port, without the link delay.
    pub gateway_direct: String,
    /// Origins besides the HMI's own (`http://<listen>`, and `http://localhost:<port>` on loopback) whose
    /// pages may open the WebSocket, e.g. a reverse proxy's `https://hmi.example.org`.
    pub allowed_origins: Vec<String>,
    /// File holding the access token; `--token-file` and `RCP_HMI_TOKEN` win. None: a random one per run.
    pub token_file: Option<PathBuf>,
    /// File holding the operator secret the HMI sends when the page gives none; `RCP_HMI_SECRET` wins.
    pub secret_file: Option<PathBuf>,
    /// Pages open at once; one more is answered 503.
    pub max_connections: usize,
    /// Largest message a page may send on the WebSocket.
    pub max_message_bytes: usize,
    /// Set: `gateway` and `gateway_direct` are TLS ports (the relay's delayed TLS port, the gateway's own), and
    /// the HMI speaks TLS to them with these files.
    pub gateway_tls: Option<GatewayTls>,
}

/// How the HMI speaks TLS to the gateway; files relative to the config file's folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatewayTls {
    /// The CA that signed the gateway's certificate (PEM).
    pub ca: PathBuf,
    /// The HMI's client certificate (PEM), for a gateway that asks for one...
    #[serde(default)]
    pub cert: Option<PathBuf>,
    /// ...and its key.
    #[serde(default)]
    pub key: Option<PathBuf>,
}

impl GatewayTls {
    pub fn files(&self) -> rcp_tls::ClientFiles {
        rcp_tls::ClientFiles { ca: self.ca.clone(), cert: self.cert.clone(), key: self.key.clone() }
    }
}

impl Default for HmiSettings {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 8047)),
            gateway: rcp_cli::DEFAULT_ADDR.to_owned(),
            gateway_direct: rcp_cli::DIRECT_ADDR.to_owned(),
            allowed_origins: vec![],
            token_file: None,
            secret_file: None,
            max_connections: 8,
            max_message_bytes: 65_536,
            gateway_tls: None,
        }
    }
}

impl HmiSettings {
    /// Reads `path`; `token_file` and `secret_file` are taken relative to its folder.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_owned(), source })?;
        let mut s = Self::from_yaml(&text).map_err(|reason| ConfigError::Parse { path: path.to_owned(), reason })?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let tls = s.gateway_tls.as_mut().map(|t| (&mut t.ca, &mut t.cert, &mut t.key));
        let (ca, cert, key) = match tls {
            Some((ca, cert, key)) => (Some(ca), cert.as_mut(), key.as_mut()),
            None => (None, None, None),
        };
        for file in [s.token_file.as_mut(), s.secret_file.as_mut(), ca, cert, key].into_iter().flatten() {
            if file.is_relative() {
                *file = dir.join(&*file);
            }
        }
        Ok(s)
    }

    pub fn from_yaml(text: &str) -> Result<Self, String> {
        serde_yaml::from_str(text).map_err(|e| e.to_string())
    }

    /// Checks what serde cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, addr) in [("gateway", &self.gateway), ("gateway_direct", &self.gateway_direct)] {
            if addr.rsplit_once(':').is_none_or(|(host, port)| host.is_empty() || port.parse::<u16>().is_err()) {
                return Err(ConfigError::Invalid { field, reason: format!("{addr:?} is not a host:port address") });
            }
        }
        for o in &self.allowed_origins {
            crate::access::normalise_origin(o).map_err(|reason| ConfigError::Invalid { field: "allowed_origins", reason })?;
        }
        if self.max_connections == 0 {
            return Err(ConfigError::Invalid { field: "max_connections", reason: "must be at least 1".into() });
        }
        if self.max_message_bytes < 1024 {
            return Err(ConfigError::Invalid { field: "max_message_bytes", reason: "must be at least 1024 (one RCP line)".into() });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_is_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/hmi.yaml");
        let shipped = HmiSettings::from_file(&path).expect("config/hmi.yaml parses");
        assert_eq!(shipped, HmiSettings::default());
        shipped.validate().expect("valid");
    }

    #[test]
    fn the_shipped_params_file_names_the_shipped_config() {
        let params = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/params.yaml");
        let file = rcp_common::params::ParamsFile::load(&params).expect("config/params.yaml parses");
        let (p, _) = file.resolve::<crate::HmiParams>(crate::NODE_NAME).expect("the rcp_hmi section fits HmiParams");
        let path = p.hmi_config_path(Some(&params)).expect("a config file is named");
        assert_eq!(path, params.with_file_name("hmi.yaml"));
        HmiSettings::from_file(&path).expect("and it parses");
        assert_eq!(crate::HmiParams::default().hmi_config_path(Some(&params)), None);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        assert!(HmiSettings::from_yaml("listen: 127.0.0.1:1\nlisten_port: 2\n").is_err());
        let bad = |yaml: &str| HmiSettings::from_yaml(yaml).expect("parses").validate().expect_err(yaml).to_string();
        assert!(bad("gateway: nowhere").starts_with("gateway:"));
        assert!(bad("allowed_origins: [\"https://a.example/path\"]").starts_with("allowed_origins:"));
        assert!(bad("max_connections: 0").starts_with("max_connections:"));
    }

    #[test]
    fn files_named_in_the_config_are_relative_to_it() {
        let dir = std::env::temp_dir().join(format!("rcp_hmi_config_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("hmi.yaml");
        std::fs::write(&path, "token_file: token\nsecret_file: /etc/rcp/secret\n").expect("write");
        let s = HmiSettings::from_file(&path).expect("parses");
        assert_eq!(s.token_file, Some(dir.join("token")));
        assert_eq!(s.secret_file, Some(PathBuf::from("/etc/rcp/secret")));
        std::fs::remove_dir_all(&dir).expect("clean");
    }
}
