//! Against certificates made by openssl (`tests/fixtures/make.sh`): subjects as openssl prints them, and real
//! handshakes over an in-memory pipe.

use std::path::PathBuf;

use tokio::io::{AsyncReadExt, AsyncWriteExt};

use super::*;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

fn subject_of(name: &str) -> String {
    let certs = load_certs("certificate", &fixture(&format!("{name}.pem"))).expect("fixture");
    subject(&certs[0]).expect("subject")
}

fn openssl_subject(name: &str) -> String {
    std::fs::read_to_string(fixture(&format!("{name}.subject"))).expect("fixture").trim_end().to_owned()
}

#[test]
fn subjects_read_as_openssl_prints_them_in_rfc2253() {
    assert_eq!(subject_of("alice"), openssl_subject("alice"));
    assert_eq!(subject_of("alice"), r"UID=a1+CN=alice,O=Lunar\, Ops,C=DE");
    assert_eq!(subject_of("mallory"), openssl_subject("mallory"));
}

#[test]
fn special_characters_are_escaped() {
    assert_eq!(escape_rfc2253("a,b+c\"d\\e<f>g;h"), r#"a\,b\+c\"d\\e\<f\>g\;h"#);
    assert_eq!(escape_rfc2253("#lead and trail "), r"\#lead and trail\ ");
    assert_eq!(escape_rfc2253(" "), r"\ ");
    assert_eq!(escape_rfc2253(""), "");
}

#[test]
fn a_missing_or_empty_file_names_itself() {
    let e = load_certs("certificate", Path::new("/nonexistent/cert.pem")).expect_err("missing");
    assert!(e.to_string().starts_with("certificate /nonexistent/cert.pem: "), "{e}");
    let empty = tempfile::NamedTempFile::new().expect("temp file");
    let e = load_certs("client CA", empty.path()).expect_err("empty");
    assert!(e.to_string().contains("no PEM certificate"), "{e}");
    let e = load_key(&fixture("ca.pem")).expect_err("a certificate is no key");
    assert!(e.to_string().starts_with("key "), "{e}");
}

#[test]
fn a_key_that_is_not_the_certificates_is_refused() {
    let files = ServerFiles { cert: fixture("gateway.pem"), key: fixture("alice.key"), client_ca: None, crl: None };
    let e = files.config().expect_err("mismatch");
    assert!(e.to_string().starts_with("certificate and key: "), "{e}");
}

#[test]
fn a_client_certificate_needs_its_key() {
    let files = ClientFiles { ca: fixture("ca.pem"), cert: Some(fixture("alice.pem")), key: None };
    assert!(files.config().is_err());
}

fn server(client_ca: bool, crl: bool) -> ServerFiles {
    ServerFiles {
        cert: fixture("gateway.pem"),
        key: fixture("gateway.key"),
        client_ca: client_ca.then(|| fixture("ca.pem")),
        crl: crl.then(|| fixture("revoked.crl")),
    }
}

fn client(who: Option<&str>) -> ClientFiles {
    ClientFiles {
        ca: fixture("ca.pem"),
        cert: who.map(|w| fixture(&format!("{w}.pem"))),
        key: who.map(|w| fixture(&format!("{w}.key"))),
    }
}

/// A handshake and one line each way; the subject the server saw, or the first side's error.
async fn handshake(server: &ServerFiles, client: &ClientFiles) -> Result<Option<String>, String> {
    let acceptor = TlsAcceptor::from(server.config().map_err(|e| e.to_string())?);
    let connector = TlsConnector::from(client.config().map_err(|e| e.to_string())?);
    let (a, b) = tokio::io::duplex(64 * 1024);
    let serve = async move {
        let mut tls = acceptor.accept(a).await.map_err(|e| format!("server: {e}"))?;
        let subject = tls.get_ref().1.peer_certificates().map(|c| subject(&c[0]).expect("subject"));
        let mut line = [0u8; 5];
        tls.read_exact(&mut line).await.map_err(|e| format!("server read: {e}"))?;
        tls.write_all(b"pong\n").await.map_err(|e| format!("server write: {e}"))?;
        tls.flush().await.map_err(|e| e.to_string())?;
        Ok::<_, String>(subject)
    };
    let talk = async move {
        let mut tls = connector.connect(server_name("127.0.0.1").expect("name"), b).await.map_err(|e| format!("client: {e}"))?;
        tls.write_all(b"ping\n").await.map_err(|e| format!("client write: {e}"))?;
        tls.flush().await.map_err(|e| e.to_string())?;
        let mut line = [0u8; 5];
        tls.read_exact(&mut line).await.map_err(|e| format!("client read: {e}"))?;
        Ok::<_, String>(line)
    };
    let (served, talked) = tokio::join!(serve, talk);
    let subject = served?;
    assert_eq!(&talked?, b"pong\n");
    Ok(subject)
}

#[tokio::test]
async fn without_a_client_ca_any_client_is_served() {
    assert_eq!(handshake(&server(false, false), &client(None)).await, Ok(None));
}

#[tokio::test]
async fn with_a_client_ca_a_client_without_certificate_is_refused_in_the_handshake() {
    let e = handshake(&server(true, false), &client(None)).await.expect_err("refused");
    assert!(e.starts_with("server: ") || e.starts_with("client"), "{e}");
    let subject = handshake(&server(true, false), &client(Some("alice"))).await.expect("served");
    assert_eq!(subject.as_deref(), Some(r"UID=a1+CN=alice,O=Lunar\, Ops,C=DE"));
}

#[tokio::test]
async fn a_revoked_certificate_is_refused_and_others_still_served() {
    assert!(handshake(&server(true, false), &client(Some("mallory"))).await.is_ok(), "valid before the CRL");
    let e = handshake(&server(true, true), &client(Some("mallory"))).await.expect_err("revoked");
    assert!(e.contains("server"), "{e}");
    assert!(handshake(&server(true, true), &client(Some("alice"))).await.is_ok());
}

#[test]
fn a_chain_is_checked_again_against_a_new_crl() {
    let mallory = load_certs("certificate", &fixture("mallory.pem")).expect("fixture");
    let before = server(true, false).client_verifier().expect("verifier").expect("client CA");
    assert!(still_valid(&*before, &mallory).is_ok());
    let after = server(true, true).client_verifier().expect("verifier").expect("client CA");
    let e = still_valid(&*after, &mallory).expect_err("revoked");
    assert!(matches!(e, rustls::Error::InvalidCertificate(rustls::CertificateError::Revoked)), "{e:?}");
    assert!(still_valid(&*after, &[]).is_err());
}

#[test]
fn a_server_name_is_an_address_or_a_dns_name() {
    assert!(server_name("127.0.0.1").is_ok());
    assert!(server_name("[::1]").is_ok());
    assert!(server_name("gateway.moon.example").is_ok());
    assert!(server_name("not a name").is_err());
}

#[test]
fn stamps_tell_a_rewritten_file() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("crl.pem");
    let mut stamps = FileStamps::new(vec![path.clone()]);
    assert!(!stamps.changed(), "still missing");
    std::fs::write(&path, "one").expect("write");
    assert!(stamps.changed());
    assert!(!stamps.changed());
    std::fs::write(&path, "longer").expect("write");
    assert!(stamps.changed());
}

#[test]
fn a_blocking_client_reads_on_one_thread_and_writes_on_another() {
    use std::io::{BufRead, BufReader, Write};
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr");
    listener.set_nonblocking(true).expect("nonblocking");
    let acceptor = TlsAcceptor::from(server(true, false).config().expect("server config"));
    let server = std::thread::spawn(move || {
        runtime.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(listener).expect("listener");
            let (sock, _) = listener.accept().await.expect("accept");
            let mut tls = acceptor.accept(sock).await.expect("handshake");
            tls.write_all(b"OK RCP hello\n").await.expect("greet");
            tls.flush().await.expect("flush");
            let mut line = [0u8; 5];
            tls.read_exact(&mut line).await.expect("read");
            tls.write_all(&line).await.expect("echo");
            tls.shutdown().await.expect("close_notify");
        })
    });
    let sock = std::net::TcpStream::connect(addr).expect("connect");
    let config = client(Some("alice")).config().expect("client config");
    let (reader, mut writer) =
        blocking::connect(sock, config, server_name("127.0.0.1").expect("name"), std::time::Duration::from_secs(10)).expect("handshake");
    let lines = std::thread::spawn(move || BufReader::new(reader).lines().collect::<Result<Vec<_>, _>>());
    writer.write_all(b"STOP\n").expect("write");
    let got = lines.join().expect("reader thread").expect("clean close");
    assert_eq!(got, ["OK RCP hello", "STOP"]);
    server.join().expect("server thread");
    writer.close();
}

#[test]
fn a_blocking_handshake_that_never_comes_times_out() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let sock = std::net::TcpStream::connect(listener.local_addr().expect("addr")).expect("connect");
    let config = client(None).config().expect("client config");
    let e = blocking::connect(sock, config, server_name("127.0.0.1").expect("name"), std::time::Duration::from_millis(200))
        .expect_err("nobody answers");
    assert_eq!(e.kind(), std::io::ErrorKind::TimedOut, "{e}");
    assert!(e.to_string().contains("no TLS handshake within 0.2 s"), "{e}");
}
