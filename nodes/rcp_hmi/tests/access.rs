//! Who may use the HMI, over real sockets (issue 15): a page of another origin gets 403, a client without the
//! token 401, the page with both 101; the first load with `?token=` sets the cookie; a connect to an address
//! that is not one of the configured gateways is refused with a message and nothing is dialled; one page more
//! than `max_connections` gets 503; an oversized message ends the socket; every answer carries the CSP.

mod common;

use common::{refused_status, until, Hmi, LIMIT, TOKEN};
use futures::{SinkExt, StreamExt};
use tokio::net::TcpListener;
use tokio_tungstenite::tungstenite::Message;

const GW: &str = "127.0.0.1:4748";
const DIRECT: &str = "127.0.0.1:4747";

#[tokio::test]
async fn the_websocket_needs_the_hmis_origin_and_its_token() {
    let hmi = Hmi::start(GW, DIRECT, |s| s.allowed_origins = vec!["https://hmi.example.org".into()]).await;
    let cookie = format!("rcp_hmi_token_{}={TOKEN}", hmi.addr.port());
    assert_eq!(refused_status(hmi.ws(Some("https://evil.example"), Some(&cookie)).await), 403, "a foreign origin, even with the token");
    assert_eq!(refused_status(hmi.ws(None, Some(&cookie)).await), 403, "no origin at all");
    assert_eq!(refused_status(hmi.ws(Some(&hmi.origin()), None).await), 401, "the right origin without the token");
    let wrong = format!("rcp_hmi_token_{}=test-token-0123456780", hmi.addr.port());
    assert_eq!(refused_status(hmi.ws(Some(&hmi.origin()), Some(&wrong)).await), 401, "a wrong token");
    let mut ws = hmi.ws(Some(&hmi.origin()), Some(&cookie)).await.expect("101 for the page");
    let hello = until(&mut ws, "hello", |v| v["type"] == "hello").await;
    assert_eq!(hello["gateways"], serde_json::json!([{"name": "delayed", "addr": GW}, {"name": "direct", "addr": DIRECT}]));
    assert_eq!(hello["secret_held"], false);
    // localhost names the same HMI, and a configured origin is let in.
    let localhost = format!("http://localhost:{}", hmi.addr.port());
    hmi.ws(Some(&localhost), Some(&cookie)).await.expect("101 for localhost");
    hmi.ws(Some("https://hmi.example.org"), Some(&cookie)).await.expect("101 for a configured origin");
    drop(ws);
    hmi.stop().await;
}

#[tokio::test]
async fn the_page_needs_the_token_and_the_first_load_sets_its_cookie() {
    let hmi = Hmi::start(GW, DIRECT, |_| {}).await;
    let none = hmi.get("/", &[]).await;
    assert!(none.starts_with("HTTP/1.1 401"), "{none}");
    assert!(none.contains("Open the URL rcp_hmi logged"), "{none}");
    assert!(!none.contains(TOKEN), "the refusal does not give the token away: {none}");
    let first = hmi.get(&format!("/?token={TOKEN}"), &[]).await;
    assert!(first.starts_with("HTTP/1.1 303"), "{first}");
    let cookie = format!("set-cookie: rcp_hmi_token_{}={TOKEN}; Path=/; HttpOnly; SameSite=Strict", hmi.addr.port());
    assert!(first.to_ascii_lowercase().contains(&cookie.to_ascii_lowercase()), "{first}");
    assert!(first.contains("location: /\r\n"), "the address bar loses the token: {first}");
    let bad = hmi.get("/?token=test-token-0123456780", &[]).await;
    assert!(bad.starts_with("HTTP/1.1 401"), "{bad}");
    let bearer = hmi.get("/app.js", &[&format!("Authorization: Bearer {TOKEN}")]).await;
    assert!(bearer.starts_with("HTTP/1.1 200"), "{bearer:.200}");
    let page = hmi.get("/", &[&format!("Cookie: rcp_hmi_token_{}={TOKEN}", hmi.addr.port())]).await;
    assert!(page.starts_with("HTTP/1.1 200"), "{page:.200}");
    let port = hmi.addr.port();
    let csp = format!(
        "content-security-policy: default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; \
         connect-src 'self' ws://127.0.0.1:{port} ws://localhost:{port}; base-uri 'none'; form-action 'self'; \
         object-src 'none'; frame-ancestors 'none'\r\n"
    );
    for answer in [&page, &none, &first] {
        assert!(answer.contains(&csp), "{answer:.600}");
        assert!(answer.contains("x-frame-options: DENY\r\n"), "{answer:.600}");
    }
    hmi.stop().await;
}

#[tokio::test]
async fn a_connect_to_an_address_not_configured_is_refused_and_nothing_is_dialled() {
    // A listener the page names: the HMI must never connect to it.
    let elsewhere = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let other = elsewhere.local_addr().expect("addr").to_string();
    let hmi = Hmi::start(GW, DIRECT, |_| {}).await;
    let mut ws = hmi.page_ws().await;
    until(&mut ws, "hello", |v| v["type"] == "hello").await;
    let connect = serde_json::json!({"type": "connect", "addr": other, "profile": "operator", "secret": "hoap3", "control": true});
    ws.send(Message::Text(connect.to_string().into())).await.expect("send");
    let e = until(&mut ws, "the refusal", |v| v["type"] == "error").await;
    let want = format!("refused: {other} is not a gateway address of this HMI; it connects only to {GW} and {DIRECT}");
    assert!(e["text"].as_str().is_some_and(|t| t.starts_with(&want)), "{e}");
    assert!(tokio::time::timeout(std::time::Duration::from_millis(300), elsewhere.accept()).await.is_err(), "the HMI dialled {other}");
    // The page's socket stays usable.
    ws.send(Message::Text(r#"{"type":"disconnect"}"#.into())).await.expect("send");
    until(&mut ws, "the link state", |v| v["type"] == "link" && v["phase"] == "disconnected").await;
    hmi.stop().await;
}

#[tokio::test]
async fn one_page_too_many_gets_503_and_an_oversized_message_ends_the_socket() {
    let hmi = Hmi::start(GW, DIRECT, |s| {
        s.max_connections = 2;
        s.max_message_bytes = 4096;
    })
    .await;
    let mut a = hmi.page_ws().await;
    let mut b = hmi.page_ws().await;
    until(&mut a, "hello", |v| v["type"] == "hello").await;
    until(&mut b, "hello", |v| v["type"] == "hello").await;
    let cookie = format!("rcp_hmi_token_{}={TOKEN}", hmi.addr.port());
    assert_eq!(refused_status(hmi.ws(Some(&hmi.origin()), Some(&cookie)).await), 503);
    // A page that sends more than the limit is cut off, and its slot is free again.
    let big = format!(r#"{{"type":"line","text":"{}"}}"#, "x".repeat(8192));
    a.send(Message::Text(big.into())).await.expect("send");
    let ended = tokio::time::timeout(LIMIT, async {
        loop {
            match a.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
                Some(Ok(_)) => {}
            }
        }
    })
    .await;
    assert!(ended.is_ok(), "the socket outlived an 8 kB message");
    let mut c = tokio::time::timeout(LIMIT, async {
        loop {
            if let Ok(ws) = hmi.ws(Some(&hmi.origin()), Some(&cookie)).await {
                return ws;
            }
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
    })
    .await
    .expect("a slot freed by the closed page");
    until(&mut c, "hello", |v| v["type"] == "hello").await;
    drop((b, c));
    hmi.stop().await;
}
