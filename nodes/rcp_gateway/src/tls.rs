//! RCP over TLS: the `tls:` section of the gateway config, and the live TLS state of a running gateway (the
//! acceptor and the client-certificate verifier, rebuilt when the CRL or the client CA file changes).
//!
//! The TLS port serves the same protocol, greeting and ids as the plain one. With a client CA, a client without
//! a certificate signed by it is refused during the handshake, and a certificate whose subject is in
//! `profiles` makes `CONNECT <that profile>` need no secret. A CRL change takes effect for new handshakes and
//! for the sessions already open: one whose certificate is revoked is told and closed.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rcp_tls::rustls::server::danger::ClientCertVerifier;
use rcp_tls::{FileStamps, ServerFiles, TlsAcceptor, TlsError};
use serde::{Deserialize, Serialize};
use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use crate::config::ConfigError;

/// The `tls:` section: served when `cert` and `key` are set.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TlsConfig {
    /// Where operators connect over TLS; the project's default `127.0.0.1:4749`.
    pub listen: SocketAddr,
    /// The gateway's certificate chain (PEM), relative to the config file's folder.
    pub cert: Option<PathBuf>,
    /// Its private key (PEM).
    pub key: Option<PathBuf>,
    /// Clients must present a certificate signed by this CA (PEM); without it any client may handshake and
    /// authenticates with CONNECT's secret as on the plain port.
    pub client_ca: Option<PathBuf>,
    /// Revoked client certificates (PEM CRLs of the client CA), re-read when the file changes.
    pub crl: Option<PathBuf>,
    /// How often the CRL and client CA files are looked at for a change, s.
    pub reload_s: f64,
    /// A client that has not finished its handshake within this long is dropped, s.
    pub handshake_timeout_s: f64,
    /// Certificate subject, as `openssl x509 -noout -subject -nameopt RFC2253` prints it (e.g.
    /// `CN=alice,O=Ground`) -> the profile its `CONNECT <profile>` gets without a secret.
    pub profiles: BTreeMap<String, String>,
}

impl Default for TlsConfig {
    fn default() -> Self {
        TlsConfig {
            listen: SocketAddr::from(([127, 0, 0, 1], 4749)),
            cert: None,
            key: None,
            client_ca: None,
            crl: None,
            reload_s: 5.0,
            handshake_timeout_s: 10.0,
            profiles: BTreeMap::new(),
        }
    }
}

impl TlsConfig {
    /// Whether the TLS port is served.
    pub fn enabled(&self) -> bool {
        self.cert.is_some() || self.key.is_some()
    }

    /// The PEM files, when served.
    pub fn files(&self) -> Option<ServerFiles> {
        Some(ServerFiles {
            cert: self.cert.clone()?,
            key: self.key.clone()?,
            client_ca: self.client_ca.clone(),
            crl: self.crl.clone(),
        })
    }

    /// Relative file names are taken from `dir` (the config file's folder).
    pub(crate) fn resolve_in(&mut self, dir: &Path) {
        for file in [&mut self.cert, &mut self.key, &mut self.client_ca, &mut self.crl].into_iter().flatten() {
            if file.is_relative() {
                *file = dir.join(&*file);
            }
        }
    }

    pub fn handshake_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.handshake_timeout_s)
    }

    pub fn reload_interval(&self) -> Duration {
        Duration::from_secs_f64(self.reload_s)
    }

    /// Checks what serde cannot; `profiles` are the gateway's CONNECT profiles.
    pub(crate) fn validate(&self, profiles: &BTreeMap<String, crate::config::ProfileConfig>) -> Result<(), ConfigError> {
        let invalid = |field: &str, reason: String| Err(ConfigError::Invalid { field: format!("tls.{field}"), reason });
        for (field, value) in [("reload_s", self.reload_s), ("handshake_timeout_s", self.handshake_timeout_s)] {
            if !(value.is_finite() && value > 0.0) {
                return invalid(field, "must be a positive number of seconds".into());
            }
        }
        if self.cert.is_some() != self.key.is_some() {
            return invalid("cert", "tls.cert and tls.key go together".into());
        }
        if self.crl.is_some() && self.client_ca.is_none() {
            return invalid("crl", "a CRL revokes client certificates: it needs tls.client_ca".into());
        }
        if !self.profiles.is_empty() && self.client_ca.is_none() {
            return invalid("profiles", "certificates map to profiles only when tls.client_ca verifies them".into());
        }
        for (subject, profile) in &self.profiles {
            if !profiles.contains_key(profile) {
                let names: Vec<&str> = profiles.keys().map(String::as_str).collect();
                return invalid("profiles", format!("{subject:?} maps to {profile:?}, which is no profile ({})", names.join(", ")));
            }
        }
        Ok(())
    }
}

/// What a running TLS port hands each handshake: the acceptor and the verifier of the moment.
#[derive(Clone)]
pub struct TlsState {
    pub acceptor: TlsAcceptor,
    /// `None` without a client CA.
    pub verifier: Option<Arc<dyn ClientCertVerifier>>,
}

impl std::fmt::Debug for TlsState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsState").field("client_certificates", &self.verifier.is_some()).finish()
    }
}

impl TlsState {
    /// Reads every file; an error names the file.
    pub fn load(files: &ServerFiles) -> Result<Self, TlsError> {
        Ok(TlsState { acceptor: TlsAcceptor::from(files.config()?), verifier: files.client_verifier()? })
    }
}

/// Looks at the CRL and client CA files every `interval` until `stop`; a changed file that loads becomes the new
/// state, one that does not is logged and the old state kept (a half-written CRL must not open or close the door).
pub async fn reload(files: ServerFiles, interval: Duration, state: watch::Sender<TlsState>, stop: CancellationToken) {
    let watched = files.reloadable();
    if watched.is_empty() {
        return;
    }
    let mut stamps = FileStamps::new(watched);
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            () = stop.cancelled() => return,
            _ = tick.tick() => {}
        }
        if !stamps.changed() {
            continue;
        }
        match TlsState::load(&files) {
            Ok(new) => {
                info!(crl = ?files.crl, "TLS client CA / CRL reloaded");
                state.send_replace(new);
            }
            Err(e) => warn!(error = %e, "TLS files changed but do not load; the previous ones stay in force"),
        }
    }
}
