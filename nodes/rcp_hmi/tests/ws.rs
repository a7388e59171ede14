//! The HMI node over real sockets, without DDS: a WebSocket client plays the page, a small TCP server plays the
//! gateway. The page's connect becomes CONNECT and CONTROL BEGIN on the gateway, lines and command states flow
//! both ways, and a gateway restart is shown and followed by a new session.

mod common;

use common::{until, Hmi, LIMIT};
use futures::SinkExt;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpListener;
use tokio_tungstenite::tungstenite::Message;

/// One gateway session: greeting, then each line answered COMPLETED with the next id (and the line's tag); returns
/// the lines read, without their tags.
async fn gateway_session(listener: &TcpListener, first_id: u64, lines: usize) -> Vec<String> {
    let (stream, _) = tokio::time::timeout(LIMIT, listener.accept()).await.expect("the HMI never connected").expect("accept");
    let (r, mut w) = stream.into_split();
    w.write_all(b"OK RCP 1.0 rcp_gateway ready, session 1\n").await.expect("greeting");
    let mut r = BufReader::new(r).lines();
    let mut got = vec![];
    for i in 0..lines {
        let l = tokio::time::timeout(LIMIT, r.next_line()).await.expect("line in time").expect("read").expect("line");
        // As the gateway does: the reply repeats the line's client tag.
        let (l, tag) = rcp_protocol::split_reply_tag(&l);
        let tag = tag.map(|t| format!(" #{t}")).unwrap_or_default();
        w.write_all(format!("OK COMMAND {} COMPLETED{tag}\n", first_id + i as u64).as_bytes()).await.expect("reply");
        got.push(l.to_owned());
    }
    got
}

#[tokio::test]
async fn page_session_flows_and_survives_a_gateway_restart() {
    let gateway = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let gw_addr = gateway.local_addr().expect("addr").to_string();
    let hmi = Hmi::start(&gw_addr, &gw_addr, |_| {}).await;

    // The page is served from the binary, to the token's holder.
    let cookie = format!("Cookie: rcp_hmi_token_{}={}", hmi.addr.port(), common::TOKEN);
    let body = hmi.get("/", &[&cookie]).await;
    assert!(body.starts_with("HTTP/1.1 200") && body.contains("HOAP-3 teleoperation"), "{body:.200}");

    let mut ws = hmi.page_ws().await;
    let hello = until(&mut ws, "hello", |v| v["type"] == "hello").await;
    assert_eq!(hello["default_addr"], gw_addr.as_str());
    until(&mut ws, "the scenario", |v| v["type"] == "scenario").await;

    let connect = serde_json::json!({"type": "connect", "addr": gw_addr, "profile": "operator", "secret": "hoap3", "control": true});
    ws.send(Message::Text(connect.to_string().into())).await.expect("send");
    let gw = tokio::spawn(async move {
        let first = gateway_session(&gateway, 1, 3).await;
        (gateway, first)
    });
    until(&mut ws, "connected", |v| v["type"] == "link" && v["phase"] == "connected").await;
    until(&mut ws, "CONNECT completed", |v| v["type"] == "cmd" && v["index"] == 0 && v["state"] == "COMPLETED").await;
    ws.send(Message::Text(r#"{"type":"line","text":"QUERY POSITION"}"#.into())).await.expect("send");
    let sent = until(&mut ws, "the line shown sent", |v| v["type"] == "cmd" && v["text"] == "QUERY POSITION").await;
    assert_eq!(sent["state"], "SENT");
    let done = until(&mut ws, "the line completed", |v| v["type"] == "cmd" && v["text"] == "QUERY POSITION" && v["state"] == "COMPLETED").await;
    assert_eq!(done["id"], 3);
    let (gateway, first) = gw.await.expect("gateway task");
    assert_eq!(first, vec!["CONNECT operator hoap3", "CONTROL BEGIN", "QUERY POSITION"]);

    // The gateway goes away (its session ended): the page is told, and the HMI opens a new session.
    let second = tokio::spawn(async move { gateway_session(&gateway, 10, 2).await });
    until(&mut ws, "reconnecting", |v| v["type"] == "link" && v["phase"] == "reconnecting").await;
    until(&mut ws, "connected again", |v| v["type"] == "link" && v["phase"] == "connected").await;
    let again = until(&mut ws, "CONNECT completed again", |v| v["type"] == "cmd" && v["index"] == 0 && v["state"] == "COMPLETED").await;
    assert_eq!(again["id"], 10);
    assert_eq!(second.await.expect("gateway task"), vec!["CONNECT operator hoap3", "CONTROL BEGIN"]);

    // A malformed page message is answered, not fatal.
    ws.send(Message::Text(r#"{"type":"fly"}"#.into())).await.expect("send");
    until(&mut ws, "an error", |v| v["type"] == "error").await;
    hmi.stop().await;
}
