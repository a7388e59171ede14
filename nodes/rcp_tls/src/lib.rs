//! RCP over TLS, shared by the gateway (server), the `rcp` client, the HMI and the delay relay (clients):
//! PEM files in, rustls configs out, and a client certificate's subject as the name a profile is mapped by.
//!
//! - [`ServerFiles::config`]: the gateway's certificate and key; with a client CA, a client without a
//!   certificate signed by it is refused during the handshake, and a CRL (PEM) revokes certificates.
//! - [`ClientFiles::config`]: the CA that signed the gateway's certificate (no system roots: an RCP gateway's
//!   certificate comes from the mission's own CA), and optionally the client's own certificate and key.
//! - [`subject`]: a certificate's subject as RFC 2253 text (`CN=alice,O=Ground`), exactly what
//!   `openssl x509 -noout -subject -nameopt RFC2253` prints after `subject=`.
//! - [`blocking`]: TLS over a blocking socket read and written from two threads (the `rcp` console).
//! - [`FileStamps`]: whether files changed since last looked at, for reloading a CRL without a restart.
//!
//! The crypto provider is rustls' `ring`, chosen explicitly so that no process-wide default is needed.

pub mod blocking;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use rustls::client::WebPkiServerVerifier;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, CertificateRevocationListDer, PrivateKeyDer, UnixTime};
use rustls::server::danger::ClientCertVerifier;
use rustls::server::WebPkiClientVerifier;
use rustls::{ClientConfig, RootCertStore, ServerConfig};

pub use rustls;
pub use tokio_rustls;
pub use tokio_rustls::{TlsAcceptor, TlsConnector};

/// A TLS set-up that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A PEM file could not be read or holds nothing usable.
    #[error("{what} {}: {reason}", path.display())]
    File { what: &'static str, path: PathBuf, reason: String },
    /// rustls refused the combination (a key that does not match the certificate, a CA that is no CA, ...).
    #[error("{what}: {source}")]
    Rustls {
        what: &'static str,
        #[source]
        source: rustls::Error,
    },
    /// The client verifier could not be built from the CA and CRLs.
    #[error("client CA {}: {reason}", path.display())]
    ClientCa { path: PathBuf, reason: String },
    /// A certificate that does not parse as X.509.
    #[error("certificate: {0}")]
    Certificate(String),
}

// rustls marks ring's provider deprecated for lacking post-quantum key exchange; aws-lc-rs would need cmake and
// a C build on every fresh machine. Classical ECDHE is what openssl peers negotiate today anyway.
#[allow(deprecated)]
fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Every object of type `T` in a PEM file, at least one; `kind` names what was looked for in the error.
fn load_all<T: PemObject>(what: &'static str, kind: &str, path: &Path) -> Result<Vec<T>, TlsError> {
    let file_error = |reason: String| TlsError::File { what, path: path.to_owned(), reason };
    let all = T::pem_file_iter(path)
        .map_err(|e| file_error(e.to_string()))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| file_error(e.to_string()))?;
    if all.is_empty() {
        return Err(file_error(format!("no PEM {kind} in it")));
    }
    Ok(all)
}

/// Every certificate of a PEM file, in order (a chain: the end entity first).
pub fn load_certs(what: &'static str, path: &Path) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    load_all(what, "certificate", path)
}

/// The private key of a PEM file (PKCS#8, PKCS#1 or SEC1).
pub fn load_key(path: &Path) -> Result<PrivateKeyDer<'static>, TlsError> {
    PrivateKeyDer::from_pem_file(path).map_err(|e| TlsError::File { what: "key", path: path.to_owned(), reason: e.to_string() })
}

/// Every CRL of a PEM file.
pub fn load_crls(path: &Path) -> Result<Vec<CertificateRevocationListDer<'static>>, TlsError> {
    load_all("CRL", "X509 CRL", path)
}

fn roots(what: &'static str, path: &Path) -> Result<RootCertStore, TlsError> {
    let mut store = RootCertStore::empty();
    for cert in load_certs(what, path)? {
        store.add(cert).map_err(|source| TlsError::Rustls { what, source })?;
    }
    Ok(store)
}

/// The files a TLS server is made of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServerFiles {
    /// The server's certificate chain (PEM), its own certificate first.
    pub cert: PathBuf,
    /// Its private key (PEM).
    pub key: PathBuf,
    /// With it, clients must present a certificate signed by this CA (PEM).
    pub client_ca: Option<PathBuf>,
    /// Certificates revoked by the client CA (PEM CRLs); only with `client_ca`.
    pub crl: Option<PathBuf>,
}

impl ServerFiles {
    /// The verifier of client certificates, when clients must have one.
    pub fn client_verifier(&self) -> Result<Option<Arc<dyn ClientCertVerifier>>, TlsError> {
        let Some(ca) = &self.client_ca else { return Ok(None) };
        let mut builder = WebPkiClientVerifier::builder_with_provider(Arc::new(roots("client CA", ca)?), provider());
        if let Some(crl) = &self.crl {
            builder = builder.with_crls(load_crls(crl)?);
        }
        let verifier = builder.build().map_err(|e| TlsError::ClientCa { path: ca.clone(), reason: e.to_string() })?;
        Ok(Some(verifier))
    }

    /// A server config: TLS 1.2 and 1.3, client certificates required when there is a client CA.
    pub fn config(&self) -> Result<Arc<ServerConfig>, TlsError> {
        let chain = load_certs("certificate", &self.cert)?;
        let key = load_key(&self.key)?;
        let builder = ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(|source| TlsError::Rustls { what: "protocol versions", source })?;
        let builder = match self.client_verifier()? {
            Some(verifier) => builder.with_client_cert_verifier(verifier),
            None => builder.with_no_client_auth(),
        };
        let config = builder
            .with_single_cert(chain, key)
            .map_err(|source| TlsError::Rustls { what: "certificate and key", source })?;
        Ok(Arc::new(config))
    }

    /// The files a CRL reload looks at: the CA and the CRL.
    pub fn reloadable(&self) -> Vec<PathBuf> {
        self.client_ca.iter().chain(self.crl.iter()).cloned().collect()
    }
}

/// Whether a client's certificate chain still passes `verifier` (e.g. after a new CRL came).
pub fn still_valid(verifier: &dyn ClientCertVerifier, chain: &[CertificateDer<'static>]) -> Result<(), rustls::Error> {
    let Some((end_entity, intermediates)) = chain.split_first() else {
        return Err(rustls::Error::NoCertificatesPresented);
    };
    verifier.verify_client_cert(end_entity, intermediates, UnixTime::now()).map(|_| ())
}

/// The files a TLS client is made of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientFiles {
    /// The CA that signed the server's certificate (PEM).
    pub ca: PathBuf,
    /// The client's own certificate chain (PEM), for a server that asks for one...
    pub cert: Option<PathBuf>,
    /// ...and its private key.
    pub key: Option<PathBuf>,
}

impl ClientFiles {
    pub fn config(&self) -> Result<Arc<ClientConfig>, TlsError> {
        let verifier = WebPkiServerVerifier::builder_with_provider(Arc::new(roots("CA", &self.ca)?), provider())
            .build()
            .map_err(|e| TlsError::ClientCa { path: self.ca.clone(), reason: e.to_string() })?;
        let builder = ClientConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(|source| TlsError::Rustls { what: "protocol versions", source })?
            .with_webpki_verifier(verifier);
        let config = match (&self.cert, &self.key) {
            (Some(cert), Some(key)) => builder
                .with_client_auth_cert(load_certs("certificate", cert)?, load_key(key)?)
                .map_err(|source| TlsError::Rustls { what: "client certificate and key", source })?,
            (None, None) => builder.with_no_client_auth(),
            (Some(cert), None) | (None, Some(cert)) => {
                return Err(TlsError::File {
                    what: "client certificate",
                    path: cert.clone(),
                    reason: "a client certificate needs its key and a key its certificate".into(),
                })
            }
        };
        Ok(Arc::new(config))
    }
}

/// The name a client connecting to `host` checks the server's certificate against (an IP address or a DNS name).
pub fn server_name(host: &str) -> Result<rustls::pki_types::ServerName<'static>, TlsError> {
    let host = host.trim_start_matches('[').trim_end_matches(']');
    rustls::pki_types::ServerName::try_from(host.to_owned())
        .map_err(|e| TlsError::Certificate(format!("{host:?} is no server name: {e}")))
}

/// The subject of a DER certificate in RFC 2253 form as openssl prints it: the last attribute first, `,` between
/// RDNs, `+` inside a multi-valued one, special characters escaped.
pub fn subject(cert: &CertificateDer<'_>) -> Result<String, TlsError> {
    let (_, parsed) = x509_parser::parse_x509_certificate(cert.as_ref()).map_err(|e| TlsError::Certificate(e.to_string()))?;
    let registry = x509_parser::objects::oid_registry();
    // As openssl's `-nameopt RFC2253` (its `dn_rev`): every attribute in reverse encoded order, `+` between two
    // of one RDN.
    let mut attributes = Vec::new();
    for (rdn_index, rdn) in parsed.subject().iter().enumerate() {
        for attr in rdn.iter() {
            let oid = attr.attr_type();
            let name = rfc2253_keyword(&oid.to_id_string())
                .map(str::to_owned)
                .or_else(|| x509_parser::objects::oid2abbrev(oid, registry).ok().map(str::to_owned))
                .unwrap_or_else(|| oid.to_id_string());
            let value = attr.as_str().map_or_else(|_| hex_value(attr.attr_value().data), escape_rfc2253);
            attributes.push((rdn_index, format!("{name}={value}")));
        }
    }
    let mut text = String::new();
    let mut previous = None;
    for (rdn_index, attribute) in attributes.into_iter().rev() {
        if let Some(previous) = previous {
            text.push(if previous == rdn_index { '+' } else { ',' });
        }
        text.push_str(&attribute);
        previous = Some(rdn_index);
    }
    Ok(text)
}

/// RFC 2253 §2.3's keywords, by OID; other attributes go by their registry name, as openssl prints them.
fn rfc2253_keyword(oid: &str) -> Option<&'static str> {
    Some(match oid {
        "2.5.4.3" => "CN",
        "2.5.4.7" => "L",
        "2.5.4.8" => "ST",
        "2.5.4.10" => "O",
        "2.5.4.11" => "OU",
        "2.5.4.6" => "C",
        "2.5.4.9" => "STREET",
        "0.9.2342.19200300.100.1.25" => "DC",
        "0.9.2342.19200300.100.1.1" => "UID",
        _ => return None,
    })
}

/// RFC 2253 §2.4: `,+"\<>;` escaped, and a leading `#` or space and a trailing space.
fn escape_rfc2253(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    let last = value.chars().count().saturating_sub(1);
    for (i, c) in value.chars().enumerate() {
        let special = matches!(c, ',' | '+' | '"' | '\\' | '<' | '>' | ';')
            || (i == 0 && (c == '#' || c == ' '))
            || (i == last && c == ' ');
        if special {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

fn hex_value(bytes: &[u8]) -> String {
    let mut out = String::from("#");
    for b in bytes {
        out.push_str(&format!("{b:02x}"));
    }
    out
}

/// The modification times of a set of files, to tell when one changed (or appeared, or vanished).
#[derive(Debug, Clone)]
pub struct FileStamps {
    files: Vec<(PathBuf, Option<(SystemTime, u64)>)>,
}

impl FileStamps {
    pub fn new(files: Vec<PathBuf>) -> Self {
        let files = files.into_iter().map(|f| (f.clone(), stamp(&f))).collect();
        FileStamps { files }
    }

    /// Whether any file changed since the last call (or since `new`).
    pub fn changed(&mut self) -> bool {
        let mut changed = false;
        for (path, seen) in &mut self.files {
            let now = stamp(path);
            if now != *seen {
                *seen = now;
                changed = true;
            }
        }
        changed
    }
}

fn stamp(path: &Path) -> Option<(SystemTime, u64)> {
    let meta = std::fs::metadata(path).ok()?;
    Some((meta.modified().ok()?, meta.len()))
}

#[cfg(test)]
mod tests;
