//! What the HMI's socket tests share: an HMI without DDS on a free port, and WebSocket clients that present
//! the page's origin and token (or not).

#![allow(dead_code, unreachable_pub)]

use std::time::Duration;

use futures::StreamExt;
use rcp_common::{Scenario, Shutdown};
use rcp_hmi::access::Token;
use rcp_hmi::config::HmiSettings;
use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

pub const LIMIT: Duration = Duration::from_secs(10);
pub const TOKEN: &str = "test-token-0123456789";

pub type Ws = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

pub struct Hmi {
    pub addr: std::net::SocketAddr,
    pub shutdown: Shutdown,
    pub task: tokio::task::JoinHandle<Result<(), rcp_hmi::HmiError>>,
}

impl Hmi {
    /// Starts an HMI on a free port whose gateways are `gateway` (delayed) and `direct`.
    pub async fn start(gateway: &str, direct: &str, tweak: impl FnOnce(&mut HmiSettings)) -> Self {
        let mut settings = HmiSettings {
            listen: "127.0.0.1:0".parse().expect("addr"),
            gateway: gateway.to_owned(),
            gateway_direct: direct.to_owned(),
            ..HmiSettings::default()
        };
        tweak(&mut settings);
        let shutdown = Shutdown::new();
        let config = rcp_hmi::HmiConfig {
            settings,
            direct_first: false,
            token: Token::parse(TOKEN).expect("token"),
            operator_secret: None,
            scenario: Scenario::lunar().expect("scenario"),
            node: None,
            ground_domain: None,
        };
        let running = rcp_hmi::start(config, shutdown.clone()).await.expect("HMI starts");
        assert_eq!(running.url, format!("http://{}/?token={TOKEN}", running.addr));
        Self { addr: running.addr, shutdown, task: running.task }
    }

    pub fn origin(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Opens the WebSocket with `origin` and `cookie` (the `Cookie` header), if given.
    pub async fn ws(&self, origin: Option<&str>, cookie: Option<&str>) -> Result<Ws, tokio_tungstenite::tungstenite::Error> {
        let mut req = format!("ws://{}/ws", self.addr).into_client_request().expect("request");
        if let Some(o) = origin {
            req.headers_mut().insert("origin", HeaderValue::from_str(o).expect("header"));
        }
        if let Some(c) = cookie {
            req.headers_mut().insert("cookie", HeaderValue::from_str(c).expect("header"));
        }
        tokio::time::timeout(LIMIT, tokio_tungstenite::connect_async(req)).await.expect("handshake in time").map(|(ws, _)| ws)
    }

    /// The WebSocket as the page opens it: its own origin, the token's cookie.
    pub async fn page_ws(&self) -> Ws {
        let cookie = format!("rcp_hmi_token_{}={TOKEN}", self.addr.port());
        self.ws(Some(&self.origin()), Some(&cookie)).await.expect("the page's WebSocket opens")
    }

    /// One raw HTTP/1.1 GET with `headers` (lines without CRLF); the whole answer.
    pub async fn get(&self, path: &str, headers: &[&str]) -> String {
        let mut s = tokio::net::TcpStream::connect(self.addr).await.expect("http");
        let mut req = format!("GET {path} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n", self.addr);
        for h in headers {
            req.push_str(h);
            req.push_str("\r\n");
        }
        req.push_str("\r\n");
        s.write_all(req.as_bytes()).await.expect("request");
        let mut answer = String::new();
        tokio::time::timeout(LIMIT, s.read_to_string(&mut answer)).await.expect("answer in time").expect("answer");
        answer
    }

    pub async fn stop(self) {
        self.shutdown.trigger();
        tokio::time::timeout(LIMIT, self.task).await.expect("HMI stops").expect("join").expect("clean stop");
    }
}

/// The HTTP status of a refused handshake.
pub fn refused_status(r: Result<Ws, tokio_tungstenite::tungstenite::Error>) -> u16 {
    match r {
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => resp.status().as_u16(),
        Err(e) => panic!("refused without an HTTP answer: {e}"),
        Ok(_) => panic!("the handshake was accepted"),
    }
}

/// Reads page messages until one satisfies `pred`, failing with `what` if none does in time.
pub async fn until(ws: &mut Ws, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    let fut = async {
        while let Some(Ok(m)) = ws.next().await {
            if let Message::Text(t) = m {
                let v: Value = serde_json::from_str(t.as_str()).expect("json from the HMI");
                if pred(&v) {
                    return v;
                }
            }
        }
        panic!("socket ended before {what}");
    };
    tokio::time::timeout(LIMIT, fut).await.unwrap_or_else(|_| panic!("never got {what}"))
}
