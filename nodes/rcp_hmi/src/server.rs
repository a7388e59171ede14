//! The HMI's edge: the HTTP server (the page, embedded) behind the [`access`](crate::access) rules, one
//! WebSocket task per open page (at most `max_connections`) driving its [`Session`] with a real TCP connection
//! and timer, and the ROS subscriptions that feed the telemetry hub.

use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use rcp_common::{qos, read, RosNode, Shutdown};
use rcp_protocol::{FrameEvent, LineFramer};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::sync::mpsc;

use crate::access::{self, Origins, Presented, Token};
use crate::protocol::{self, ServerMsg};
use crate::session::{Action, Input, Session};
use crate::telemetry::{self, topics, Hub, Telemetry, Throttle};

/// The page, served from the binary.
pub const INDEX_HTML: &str = include_str!("page/index.html");
pub const APP_JS: &str = include_str!("page/app.js");
pub const STYLE_CSS: &str = include_str!("page/style.css");

/// Longest wait for the gateway's TCP connection to open.
pub(crate) const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// A gateway that takes no byte for this long is treated as gone.
pub(crate) const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// Gateway lines are short; a far longer one is cut.
pub(crate) const MAX_LINE_BYTES: usize = 64 * 1024;
/// TCP events waiting for one page's task.
const TCP_EVENTS: usize = 256;

/// What every page task shares.
#[derive(Debug)]
pub(crate) struct AppState {
    pub(crate) hub: Hub,
    pub(crate) hello: ServerMsg,
    pub(crate) shutdown: Shutdown,
    /// The port served on, which names the token's cookie.
    pub(crate) port: u16,
    pub(crate) token: Token,
    pub(crate) origins: Origins,
    pub(crate) csp: String,
    /// One permit per open page.
    pub(crate) pages: Arc<tokio::sync::Semaphore>,
    pub(crate) max_connections: usize,
    pub(crate) max_message_bytes: usize,
    /// The addresses a page may connect to.
    pub(crate) gateways: Vec<String>,
    pub(crate) operator_secret: Option<String>,
    /// Set: the gateway addresses are TLS ports, and this is how to speak to them.
    pub(crate) gateway_tls: Option<Arc<rcp_tls::rustls::ClientConfig>>,
}

/// The writing half of a connection to the gateway, plain or TLS.
type GatewayWriter = Box<dyn tokio::io::AsyncWrite + Send + Unpin>;

pub(crate) fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }))
        .route("/app.js", get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }))
        .route("/style.css", get(|| async { asset("text/css; charset=utf-8", STYLE_CSS) }))
        .route("/ws", get(ws_upgrade))
        .layer(axum::middleware::from_fn_with_state(state.clone(), guard))
        .with_state(state)
}

/// Every request passes here: the WebSocket's origin, then the token (see [`access`]); every answer gets the
/// security headers.
async fn guard(State(state): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let headers = req.headers();
    let is_ws = req.uri().path() == "/ws";
    let response = if is_ws && !state.origins.allows(headers.get(header::ORIGIN).and_then(|v| v.to_str().ok())) {
        let origin = headers.get(header::ORIGIN).map(|v| String::from_utf8_lossy(v.as_bytes()).into_owned());
        tracing::warn!(origin = ?origin, "WebSocket refused: not a page of this HMI");
        (StatusCode::FORBIDDEN, "rcp_hmi: pages of this origin may not use the HMI\n").into_response()
    } else {
        let cookies = headers.get_all(header::COOKIE).iter().filter_map(|v| v.to_str().ok());
        let authorization = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
        match access::check_request(&state.token, state.port, cookies, authorization, req.uri().query()) {
            Presented::Valid => next.run(req).await,
            // A WebSocket client that cannot set headers may carry it in the URL; it has no address bar.
            Presented::ValidInQuery if is_ws => next.run(req).await,
            Presented::ValidInQuery => {
                let path = req.uri().path().to_owned();
                let mut r = (StatusCode::SEE_OTHER, [(header::LOCATION, path)]).into_response();
                if let Ok(v) = HeaderValue::from_str(&access::set_cookie(state.port, &state.token)) {
                    r.headers_mut().insert(header::SET_COOKIE, v);
                }
                r
            }
            Presented::Missing => {
                let text = format!(
                    "rcp_hmi: this page needs the HMI's access token. Open the URL rcp_hmi logged when it started \
                     (http://127.0.0.1:{}/?token=...), or set the token with RCP_HMI_TOKEN or --token-file.\n",
                    state.port
                );
                (StatusCode::UNAUTHORIZED, [(header::WWW_AUTHENTICATE, "Bearer realm=\"rcp_hmi\"")], text).into_response()
            }
        }
    };
    secured(&state, response)
}

fn secured(state: &AppState, mut r: Response) -> Response {
    let ok = r.status() == StatusCode::OK;
    let h = r.headers_mut();
    if let Ok(v) = HeaderValue::from_str(&state.csp) {
        h.insert(header::CONTENT_SECURITY_POLICY, v);
    }
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    // The first load's URL carries the token: no other site may see it as a referrer.
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    if !ok {
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    }
    r
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, content_type), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

async fn ws_upgrade(ws: WebSocketUpgrade, State(state): State<Arc<AppState>>) -> Response {
    let Ok(permit) = state.pages.clone().try_acquire_owned() else {
        tracing::warn!(max_connections = state.max_connections, "WebSocket refused: too many pages open");
        let text = format!("rcp_hmi: {} pages are open already, the most it serves (max_connections); close one\n", state.max_connections);
        return (StatusCode::SERVICE_UNAVAILABLE, text).into_response();
    };
    ws.max_message_size(state.max_message_bytes).max_frame_size(state.max_message_bytes).on_upgrade(move |socket| async move {
        page_task(socket, state).await;
        drop(permit);
    })
}

fn now_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_millis() as u64).unwrap_or(0)
}

/// What the TCP side reports to the page task; the generation tells a stale connection's events apart.
enum TcpEvent {
    Up(GatewayWriter),
    Line(String),
    Down(String),
}

impl std::fmt::Debug for TcpEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TcpEvent::Up(_) => f.write_str("Up"),
            TcpEvent::Line(l) => f.debug_tuple("Line").field(l).finish(),
            TcpEvent::Down(r) => f.debug_tuple("Down").field(r).finish(),
        }
    }
}

/// Drives one page: its WebSocket, its RCP session, its share of the telemetry.
async fn page_task(mut ws: WebSocket, state: Arc<AppState>) {
    let (latest, mut telemetry) = state.hub.subscribe();
    if send_json(&mut ws, &state.hello).await.is_err() {
        return;
    }
    for t in latest {
        if send_telemetry(&mut ws, t).await.is_err() {
            return;
        }
    }
    let mut session = Session::new(state.gateways.clone(), state.operator_secret.clone());
    let (tcp_tx, mut tcp_rx) = mpsc::channel::<(u64, TcpEvent)>(TCP_EVENTS);
    let mut generation = 0u64;
    let mut writer: Option<GatewayWriter> = None;
    let mut reader: Option<tokio::task::JoinHandle<()>> = None;
    let mut retry: Option<std::pin::Pin<Box<tokio::time::Sleep>>> = None;
    loop {
        let input = tokio::select! {
            () = state.shutdown.wait() => break,
            msg = ws.recv() => match msg {
                Some(Ok(Message::Text(text))) => match protocol::parse_client(text.as_str()) {
                    Ok(m) => Input::Page(m),
                    Err(e) => {
                        if send_json(&mut ws, &ServerMsg::Error { text: e }).await.is_err() { break }
                        continue;
                    }
                },
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => continue,
            },
            ev = tcp_rx.recv() => match ev {
                Some((g, ev)) if g == generation => match ev {
                    TcpEvent::Up(w) => { writer = Some(w); Input::TcpUp }
                    TcpEvent::Line(l) => Input::TcpLine(l),
                    TcpEvent::Down(r) => { writer = None; Input::TcpDown(r) }
                },
                Some(_) => continue,
                None => break,
            },
            () = async { if let Some(r) = retry.as_mut() { r.await } else { std::future::pending().await } } => {
                retry = None;
                Input::RetryDue
            }
            t = telemetry.recv() => match t {
                Ok(t) => {
                    if send_telemetry(&mut ws, t).await.is_err() { break }
                    continue;
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
            },
        };
        let mut pending = vec![input];
        while let Some(input) = pending.pop() {
            for action in session.handle(input, now_ms()) {
                match action {
                    Action::Open(addr) => {
                        generation += 1;
                        writer = None;
                        if let Some(r) = reader.take() {
                            r.abort();
                        }
                        reader = Some(tokio::spawn(connect(addr, state.gateway_tls.clone(), generation, tcp_tx.clone())));
                    }
                    Action::Send(line) => {
                        let Some(w) = writer.as_mut() else { continue };
                        let mut bytes = line.into_bytes();
                        bytes.push(b'\n');
                        // A TLS writer holds records until flushed.
                        match tokio::time::timeout(WRITE_TIMEOUT, async { w.write_all(&bytes).await?; w.flush().await }).await {
                            Ok(Ok(())) => {}
                            Ok(Err(e)) => {
                                writer = None;
                                pending.push(Input::TcpDown(format!("write failed: {e}")));
                            }
                            Err(_) => {
                                writer = None;
                                pending.push(Input::TcpDown("the gateway took no data for 10 s".into()));
                            }
                        }
                    }
                    Action::Close => {
                        generation += 1;
                        if let Some(mut w) = writer.take() {
                            let _ = w.shutdown().await;
                        }
                        if let Some(r) = reader.take() {
                            r.abort();
                        }
                    }
                    Action::RetryAfter(d) => retry = Some(Box::pin(tokio::time::sleep(d))),
                    Action::CancelRetry => retry = None,
                    Action::ToPage(m) => {
                        if send_json(&mut ws, &m).await.is_err() {
                            return;
                        }
                    }
                }
            }
        }
    }
    if let Some(mut w) = writer.take() {
        let _ = w.shutdown().await;
    }
    if let Some(r) = reader.take() {
        r.abort();
    }
}

async fn send_json(ws: &mut WebSocket, m: &ServerMsg) -> Result<(), axum::Error> {
    let text = serde_json::to_string(m).unwrap_or_else(|_| r#"{"type":"error","text":"unencodable"}"#.into());
    ws.send(Message::Text(text.into())).await
}

async fn send_telemetry(ws: &mut WebSocket, t: Telemetry) -> Result<(), axum::Error> {
    match t {
        Telemetry::Json(s) => ws.send(Message::Text(s.as_ref().into())).await,
        Telemetry::Frame(b) => ws.send(Message::Binary(axum::body::Bytes::copy_from_slice(&b))).await,
    }
}

/// Opens the connection (with its TLS handshake when the gateways are TLS ports) and reads it until it ends,
/// reporting to the page task.
async fn connect(
    addr: String,
    tls: Option<Arc<rcp_tls::rustls::ClientConfig>>,
    generation: u64,
    tx: mpsc::Sender<(u64, TcpEvent)>,
) {
    let down = |text: String| {
        let tx = tx.clone();
        async move {
            let _ = tx.send((generation, TcpEvent::Down(text))).await;
        }
    };
    let stream = match tokio::time::timeout(CONNECT_TIMEOUT, TcpStream::connect(&addr)).await {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return down(format!("cannot connect to {addr}: {e}")).await,
        Err(_) => return down(format!("no answer from {addr} within 3 s")).await,
    };
    let _ = stream.set_nodelay(true);
    let (read, write): (Box<dyn tokio::io::AsyncRead + Send + Unpin>, GatewayWriter) = match tls {
        None => {
            let (read, write) = stream.into_split();
            (Box::new(read), Box::new(write))
        }
        Some(config) => {
            let host = addr.rsplit_once(':').map_or(addr.as_str(), |(host, _)| host);
            let name = match rcp_tls::server_name(host) {
                Ok(name) => name,
                Err(e) => return down(format!("TLS to {addr}: {e}")).await,
            };
            let handshake = rcp_tls::TlsConnector::from(config).connect(name, stream);
            match tokio::time::timeout(CONNECT_TIMEOUT, handshake).await {
                Ok(Ok(tls)) => {
                    let (read, write) = tokio::io::split(tls);
                    (Box::new(read), Box::new(write))
                }
                Ok(Err(e)) => return down(format!("TLS handshake with {addr} failed: {e}")).await,
                Err(_) => return down(format!("no TLS handshake with {addr} within 3 s")).await,
            }
        }
    };
    if tx.send((generation, TcpEvent::Up(write))).await.is_err() {
        return;
    }
    let mut read = read;
    let mut framer = LineFramer::new(MAX_LINE_BYTES);
    let mut buf = vec![0u8; 8192];
    loop {
        let n = match read.read(&mut buf).await {
            Ok(0) => return down("closed by the gateway".into()).await,
            Ok(n) => n,
            Err(e) => return down(format!("connection broken: {e}")).await,
        };
        framer.push(&buf[..n]);
        while let Some(ev) = framer.next_event() {
            if let FrameEvent::Line(bytes) = ev {
                if tx.send((generation, TcpEvent::Line(String::from_utf8_lossy(&bytes).into_owned()))).await.is_err() {
                    return;
                }
            }
        }
    }
}

/// Subscribes to the ground-domain telemetry and feeds the hub until `shutdown`.
pub(crate) fn spawn_telemetry(node: &mut RosNode, state: Arc<AppState>) -> Result<(), rcp_common::CommonError> {
    use rcp_msgs::nav_msgs::Odometry;
    use rcp_msgs::rcp::{LinkState, ObjectDetections};
    use rcp_msgs::sensor_msgs::{CompressedImage, JointState};
    // Best effort matches reliable publishers and best-effort ones alike.
    let q = qos::sensor(5);
    let camera = node.subscription::<CompressedImage>(topics::CAMERA, &q)?;
    let detections = node.subscription::<ObjectDetections>(topics::DETECTIONS, &q)?;
    let odom = node.subscription::<Odometry>(topics::ODOM, &q)?;
    let joints = node.subscription::<JointState>(topics::JOINT_STATES, &q)?;
    let link = node.subscription::<LinkState>(topics::LINK_STATE, &q)?;
    let s = state.clone();
    tokio::spawn(read::until_shutdown(camera, topics::CAMERA, state.shutdown.clone(), move |m: CompressedImage| {
        let received = rcp_common::clock::system_now_ns();
        let frame = protocol::encode_frame(telemetry::stamp_ns(&m.header.stamp), received, &m.data);
        s.hub.publish("camera", Telemetry::Frame(Arc::from(frame)));
    }));
    let s = state.clone();
    tokio::spawn(read::until_shutdown(detections, topics::DETECTIONS, state.shutdown.clone(), move |m: ObjectDetections| s.hub.publish_json("detections", &telemetry::detections_json(&m))));
    let s = state.clone();
    tokio::spawn(read::until_shutdown(odom, topics::ODOM, state.shutdown.clone(), move |m: Odometry| s.hub.publish_json("odom", &telemetry::odom_json(&m))));
    let s = state.clone();
    let mut throttle = Throttle::new(telemetry::JOINTS_PERIOD);
    tokio::spawn(read::until_shutdown(joints, topics::JOINT_STATES, state.shutdown.clone(), move |m: JointState| {
        if throttle.admit(std::time::Instant::now()) {
            s.hub.publish_json("joints", &telemetry::joints_json(&m));
        }
    }));
    let s = state.clone();
    tokio::spawn(read::until_shutdown(link, topics::LINK_STATE, state.shutdown.clone(), move |m: LinkState| s.hub.publish_json("link_state", &telemetry::link_state_json(&m))));
    Ok(())
}

