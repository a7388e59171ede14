//! The gateway's IO shell: the TCP listener, one reader and one writer task per session, the state task that owns
//! the [`GatewayCore`], and the tasks that carry robot requests to the [`RobotPort`]. It keeps no time for the
//! robot: the port's calls resolve within their limits by its contract. Somewhat over 500 lines: the session
//! tasks, the state task and the robot tasks are one pipeline whose channel types are private to it.

use std::collections::HashMap;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use rcp_protocol::encode::Refusal;
use rcp_protocol::{parse_tagged_line, Command, CommandId, FrameEvent, LineFramer};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::tcp::OwnedReadHalf;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc, oneshot, watch, Semaphore};
use tokio::time::{sleep_until, timeout, Instant, Sleep};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, info_span, warn, Instrument};

use crate::config::GatewayConfig;
use crate::core::{Action, Certificate, CloseReason, GatewayCore, RobotReply, RobotRequest, SessionId};
use crate::limits::LineRate;
use crate::robot::{MotionEvent, MotionGoal, RobotPort};
use crate::tls::TlsState;
use crate::transcript::{Direction, TranscriptEntry, TranscriptSink};

/// Lines from all readers waiting for the state task. Bounded: a flood from clients slows their reading, not
/// the gateway's memory.
const INPUT_QUEUE: usize = 4096;
/// STOP lines waiting for the state task, which takes them before any other line.
const STOP_QUEUE: usize = 256;
/// Robot replies waiting for the state task.
const ROBOT_REPLY_QUEUE: usize = 1024;
/// Bytes read from a socket at a time.
const READ_CHUNK: usize = 4096;
/// Bytes gathered before one write.
const WRITE_BATCH: usize = 16 * 1024;
/// How long a refused connection is given to read its refusal.
const REFUSAL_TIMEOUT: Duration = Duration::from_secs(1);

/// Why the gateway could not run.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The config does not hold together.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A TLS file could not be used.
    #[error("TLS: {0}")]
    Tls(#[from] rcp_tls::TlsError),
    /// The listen address could not be bound.
    #[error("cannot listen on {addr}")]
    Bind {
        /// Where.
        addr: SocketAddr,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// A bound gateway, not yet serving: lets tests bind port 0 and read the port before [`Gateway::run`].
#[derive(Debug)]
pub struct Gateway<R> {
    listener: TcpListener,
    tls: Option<TlsPort>,
    config: Arc<GatewayConfig>,
    robot: Arc<R>,
    transcript: Arc<dyn TranscriptSink>,
}

impl std::fmt::Debug for dyn TranscriptSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TranscriptSink")
    }
}

/// The TLS listener and what its handshakes use.
#[derive(Debug)]
struct TlsPort {
    listener: TcpListener,
    state: TlsState,
}

enum Input {
    Open {
        peer: SocketAddr,
        certificate: Option<Certificate>,
        out: mpsc::Sender<String>,
        abort: CancellationToken,
        reply: oneshot::Sender<SessionId>,
    },
    /// The `seq`-th line of the session (from 1): a STOP may come on the STOP queue ahead of lines of other
    /// sessions, never ahead of its own session's earlier lines.
    Line { session: SessionId, seq: u64, event: FrameEvent },
    Closed { session: SessionId },
    /// A new CRL revokes the session's certificate.
    Revoked { session: SessionId },
}

/// The two ways into the state task: every line in order, and STOP lines, which it takes first.
#[derive(Clone)]
struct Inputs {
    lines: mpsc::Sender<Input>,
    stops: mpsc::Sender<Input>,
}

struct SessionIo {
    out: mpsc::Sender<String>,
    /// Cancelled only on overflow: the writer then drops the connection without flushing. (A token rather than
    /// a oneshot, because dropping it on a normal close must not abort.)
    abort: CancellationToken,
    /// The last line of the session handed to the core.
    handled: u64,
    /// Lines that came before one of their session's earlier lines (a STOP that overtook), until it comes.
    early: Vec<(u64, FrameEvent)>,
}

/// A STOP or DIRECT STOP (of everything or of one command, tagged or not): taken before every other waiting line,
/// and never held by the line rate.
fn is_stop(event: &FrameEvent) -> bool {
    let FrameEvent::Line(bytes) = event else { return false };
    // Every line passes here: only one beginning with STOP or DIRECT is worth parsing.
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    let mut head = [0u8; 6];
    let n = (bytes.len() - start).min(head.len());
    for (d, s) in head.iter_mut().zip(&bytes[start..start + n]) {
        *d = s.to_ascii_uppercase();
    }
    if !(head[..n].starts_with(b"STOP") || head[..n].starts_with(b"DIRECT")) {
        return false;
    }
    let stop = |c: &Command| matches!(c, Command::Stop | Command::StopOne { .. });
    match parse_tagged_line(bytes).0 {
        Ok(Command::Direct(inner)) => stop(&inner),
        Ok(command) => stop(&command),
        Err(_) => false,
    }
}

/// TCP keepalive, so that a peer gone without a FIN (a cut link, a powered-off laptop) is found.
fn keep_alive(stream: &TcpStream, idle: Duration) {
    let keepalive = socket2::TcpKeepalive::new().with_time(idle).with_interval(idle / 3 + Duration::from_secs(1)).with_retries(3);
    if let Err(e) = socket2::SockRef::from(stream).set_tcp_keepalive(&keepalive) {
        debug!(error = %e, "cannot set TCP keepalive");
    }
}

impl<R: RobotPort> Gateway<R> {
    /// Checks the config and binds its listen address.
    pub async fn bind(config: GatewayConfig, robot: Arc<R>, transcript: Arc<dyn TranscriptSink>) -> Result<Self, GatewayError> {
        config.validate()?;
        config.check_exposure()?;
        let tls = match config.tls.files() {
            Some(files) => {
                // Every file is read before anything listens: a wrong path ends the start with its name.
                let state = TlsState::load(&files)?;
                let addr = config.tls.listen;
                let listener = TcpListener::bind(addr).await.map_err(|source| GatewayError::Bind { addr, source })?;
                Some(TlsPort { listener, state })
            }
            None => None,
        };
        let listener =
            TcpListener::bind(config.listen).await.map_err(|source| GatewayError::Bind { addr: config.listen, source })?;
        Ok(Gateway { listener, tls, config: Arc::new(config), robot, transcript })
    }

    /// The TLS port actually bound, when TLS is served.
    pub fn local_tls_addr(&self) -> Option<SocketAddr> {
        self.tls.as_ref().and_then(|t| t.listener.local_addr().ok())
    }

    /// The address actually bound (the port when the config said 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.listener.local_addr().unwrap_or(self.config.listen)
    }

    /// Serves until `shutdown` resolves; then stops accepting, cancels running motions, tells every session and
    /// closes it, and returns once every session task has ended.
    pub async fn run(self, shutdown: impl Future<Output = ()> + Send) -> Result<(), GatewayError> {
        let Gateway { listener, tls, config, robot, transcript } = self;
        let addr = listener.local_addr().map_or(config.listen, |a| a);
        let (tls_listener, tls_state) = match tls {
            Some(TlsPort { listener, state }) => {
                // One line for both ports: the launcher's banner reads them from it.
                let tls = listener.local_addr().map_or(config.tls.listen, |a| a);
                info!(%addr, %tls, client_certificates = state.verifier.is_some(), "RCP gateway listening");
                (Some(listener), Some(watch::channel(state).0))
            }
            None => {
                info!(%addr, "RCP gateway listening");
                (None, None)
            }
        };
        // At most half the slots may be mid-handshake: a client that never finishes one holds its slot only
        // for the handshake timeout, and never all of them.
        let handshakes = Arc::new(Semaphore::new((config.max_sessions / 2).max(1)));
        let stop = CancellationToken::new();
        let connections = TaskTracker::new();
        let (input_tx, input_rx) = mpsc::channel(INPUT_QUEUE);
        let (stop_tx, stop_rx) = mpsc::channel(STOP_QUEUE);
        let input_tx = Inputs { lines: input_tx, stops: stop_tx };
        let state = tokio::spawn(state_task(config.clone(), robot.clone(), transcript, input_rx, stop_rx, stop.clone()));
        let sessions = Arc::new(Semaphore::new(config.max_sessions));
        if let (Some(files), Some(state)) = (config.tls.files(), &tls_state) {
            connections.spawn(crate::tls::reload(files, config.tls.reload_interval(), state.clone(), stop.clone()));
        }
        tokio::pin!(shutdown);
        loop {
            tokio::select! {
                () = &mut shutdown => break,
                accepted = accept_tls(tls_listener.as_ref()) => {
                    let (stream, peer) = match accepted {
                        Ok(pair) => pair,
                        Err(e) => {
                            warn!(error = %e, "TLS accept failed");
                            continue;
                        }
                    };
                    let _ = stream.set_nodelay(true);
                    keep_alive(&stream, config.keepalive());
                    let (Some(state), Ok(permit), Ok(handshake)) =
                        (&tls_state, sessions.clone().try_acquire_owned(), handshakes.clone().try_acquire_owned())
                    else {
                        // No plaintext refusal on a TLS port: the client could not read it.
                        debug!(%peer, "TLS connection refused: no free slot");
                        continue;
                    };
                    let input = input_tx.clone();
                    let config = config.clone();
                    let state = state.subscribe();
                    connections.spawn(async move {
                        tls_connection(stream, peer, config, input, state, handshake).instrument(info_span!("session", %peer, tls = true)).await;
                        drop(permit);
                    });
                }
                accepted = listener.accept() => {
                    let (stream, peer) = match accepted {
                        Ok(pair) => pair,
                        Err(e) => {
                            // Per-connection errors (e.g. reset before accept) must not stop the server.
                            warn!(error = %e, "accept failed");
                            continue;
                        }
                    };
                    let _ = stream.set_nodelay(true);
                    keep_alive(&stream, config.keepalive());
                    match sessions.clone().try_acquire_owned() {
                        Ok(permit) => {
                            let input = input_tx.clone();
                            let config = config.clone();
                            connections.spawn(async move {
                                let (reader, writer) = stream.into_split();
                                connection(reader, writer, peer, None, config, input, CancellationToken::new())
                                    .instrument(info_span!("session", %peer))
                                    .await;
                                drop(permit);
                            });
                        }
                        Err(_) => {
                            let max = config.max_sessions;
                            connections.spawn(refuse(stream, max));
                        }
                    }
                }
            }
        }
        drop(listener);
        drop(tls_listener);
        stop.cancel();
        drop(input_tx);
        if let Err(e) = state.await {
            warn!(error = %e, "state task ended abnormally");
        }
        connections.close();
        // Writers flush within the write timeout; beyond it a peer that does not read is abandoned.
        let _ = timeout(config.write_timeout() + Duration::from_secs(1), connections.wait()).await;
        info!("RCP gateway stopped");
        Ok(())
    }
}

/// Binds `config.listen` and serves until `shutdown` resolves.
pub async fn run<R: RobotPort>(
    config: GatewayConfig,
    robot: Arc<R>,
    transcript: Arc<dyn TranscriptSink>,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), GatewayError> {
    Gateway::bind(config, robot, transcript).await?.run(shutdown).await
}

async fn refuse(mut stream: TcpStream, max: usize) {
    let line = format!("{}\n", Refusal::too_many_sessions(max));
    let _ = timeout(REFUSAL_TIMEOUT, stream.write_all(line.as_bytes())).await;
    let _ = timeout(REFUSAL_TIMEOUT, stream.shutdown()).await;
}

/// The TLS port's next connection; never, without one.
async fn accept_tls(listener: Option<&TcpListener>) -> std::io::Result<(TcpStream, SocketAddr)> {
    match listener {
        Some(listener) => listener.accept().await,
        None => std::future::pending().await,
    }
}

/// One TLS client: the handshake within its timeout, then a session as on the plain port, with the certificate's
/// subject and profile; a new CRL that revokes the certificate ends the session.
async fn tls_connection(
    stream: TcpStream,
    peer: SocketAddr,
    config: Arc<GatewayConfig>,
    input: Inputs,
    mut state: watch::Receiver<TlsState>,
    handshake: tokio::sync::OwnedSemaphorePermit,
) {
    let acceptor = state.borrow_and_update().acceptor.clone();
    let tls = match timeout(config.tls.handshake_timeout(), acceptor.accept(stream)).await {
        Ok(Ok(tls)) => tls,
        Ok(Err(e)) => {
            // A client without a valid certificate, a plaintext client, a scanner: logged, never a session.
            info!(error = %e, "TLS handshake refused");
            return;
        }
        Err(_) => {
            info!(timeout_s = config.tls.handshake_timeout_s, "TLS handshake not finished in time; closed");
            return;
        }
    };
    drop(handshake);
    let chain: Vec<_> = tls.get_ref().1.peer_certificates().map(<[_]>::to_vec).unwrap_or_default();
    let certificate = match chain.first().map(rcp_tls::subject) {
        Some(Ok(subject)) => {
            let profile = config.tls.profiles.get(&subject).cloned();
            info!(%subject, profile = profile.as_deref().unwrap_or("-"), "TLS client certificate");
            Some(Certificate { subject, profile })
        }
        Some(Err(e)) => {
            warn!(error = %e, "TLS client certificate has no readable subject; closed");
            return;
        }
        None => None,
    };
    let revoked = CancellationToken::new();
    let watch_revocation = {
        let revoked = revoked.clone();
        let subject = certificate.as_ref().map(|c| c.subject.clone());
        async move {
            if chain.is_empty() {
                return std::future::pending::<()>().await;
            }
            while state.changed().await.is_ok() {
                let Some(verifier) = state.borrow_and_update().verifier.clone() else { continue };
                if let Err(e) = rcp_tls::still_valid(&*verifier, &chain) {
                    warn!(subject = subject.as_deref().unwrap_or(""), error = %e, "TLS client certificate no longer valid: closing the session");
                    revoked.cancel();
                    break;
                }
            }
            std::future::pending::<()>().await;
        }
    };
    let (reader, writer) = tokio::io::split(tls);
    tokio::select! {
        () = connection(reader, writer, peer, certificate, config, input, revoked) => {}
        // Never: the watch ends only by cancelling the session, which the connection ends on.
        () = watch_revocation => {}
    }
}

/// A session's incoming bytes: plain TCP (which holds no buffer while idle), or any stream (TLS over TCP).
trait SessionRead: Send {
    /// Waits for bytes and gives what came to `framer`: how many, 0 at the end of the stream.
    fn read_into(&mut self, framer: &mut LineFramer) -> impl Future<Output = std::io::Result<usize>> + Send;
}

impl SessionRead for OwnedReadHalf {
    async fn read_into(&mut self, framer: &mut LineFramer) -> std::io::Result<usize> {
        loop {
            self.readable().await?;
            // The chunk lives only between awaits, so an idle session holds no read buffer.
            let mut chunk = [0u8; READ_CHUNK];
            match self.try_read(&mut chunk) {
                Ok(n) => {
                    framer.push(&chunk[..n]);
                    return Ok(n);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

impl<S: AsyncRead + Send> SessionRead for tokio::io::ReadHalf<S> {
    async fn read_into(&mut self, framer: &mut LineFramer) -> std::io::Result<usize> {
        let mut chunk = [0u8; READ_CHUNK];
        let n = self.read(&mut chunk).await?;
        framer.push(&chunk[..n]);
        Ok(n)
    }
}

/// One client: registers with the state task, then reads and frames lines until EOF, error, the writer's end, or
/// `revoked`.
async fn connection<W: AsyncWrite + Unpin + Send + 'static>(
    reader: impl SessionRead,
    writer: W,
    peer: SocketAddr,
    certificate: Option<Certificate>,
    config: Arc<GatewayConfig>,
    input: Inputs,
    revoked: CancellationToken,
) {
    let (out_tx, out_rx) = mpsc::channel(config.output_queue_lines);
    let abort = CancellationToken::new();
    let (reply_tx, reply_rx) = oneshot::channel();
    if input.lines.send(Input::Open { peer, certificate, out: out_tx, abort: abort.clone(), reply: reply_tx }).await.is_err() {
        return;
    }
    let Ok(session) = reply_rx.await else { return };
    debug!(session = session.0, "session opened");
    let (done_tx, mut done_rx) = oneshot::channel();
    let write_timeout = config.write_timeout();
    tokio::spawn(
        async move {
            write_lines(writer, out_rx, abort, write_timeout).await;
            let _ = done_tx.send(());
        }
        .in_current_span(),
    );
    let rate = LineRate::new(config.line_rate_hz, config.line_burst, Instant::now().into_std());
    tokio::select! {
        () = read_lines(reader, session, config.max_line_bytes, rate, &input, &mut done_rx) => {
            let _ = input.lines.send(Input::Closed { session }).await;
        }
        () = revoked.cancelled() => {
            // The core tells the session why and closes it; the writer flushes that and ends.
            let _ = input.lines.send(Input::Revoked { session }).await;
            let _ = timeout(write_timeout, done_rx).await;
        }
    }
    debug!(session = session.0, "session closed");
}

/// Frames the session's lines and hands them on: a STOP at once by the STOP queue, every other line within the
/// session's line rate (beyond it the reader waits, and the client's further lines wait in its socket).
async fn read_lines(
    mut reader: impl SessionRead,
    session: SessionId,
    max_line_bytes: usize,
    mut rate: LineRate,
    input: &Inputs,
    writer_done: &mut oneshot::Receiver<()>,
) {
    let mut framer = LineFramer::new(max_line_bytes);
    let mut seq = 0u64;
    loop {
        let read = tokio::select! {
            read = reader.read_into(&mut framer) => read,
            _ = &mut *writer_done => return,
        };
        if !matches!(read, Ok(n) if n > 0) {
            // A last line without newline (e.g. `printf 'STOP' | nc`) still gets its answer.
            if let Some(event) = framer.finish() {
                let _ = input.lines.send(Input::Line { session, seq: seq + 1, event }).await;
            }
            return;
        }
        while let Some(event) = framer.next_event() {
            seq += 1;
            let queue = if is_stop(&event) {
                &input.stops
            } else {
                if let Some(wait) = rate.take(Instant::now().into_std()) {
                    tokio::select! {
                        () = tokio::time::sleep(wait) => {}
                        _ = &mut *writer_done => return,
                    }
                }
                &input.lines
            };
            if queue.send(Input::Line { session, seq, event }).await.is_err() {
                return;
            }
        }
    }
}

/// Writes queued lines in batches until the queue closes (normal end: everything is flushed) or `abort` fires
/// (overflow: drop at once).
async fn write_lines(
    mut writer: impl AsyncWrite + Unpin,
    mut lines: mpsc::Receiver<String>,
    abort: CancellationToken,
    write_timeout: Duration,
) {
    let mut batch = Vec::new();
    loop {
        let first = tokio::select! {
            biased;
            () = abort.cancelled() => return,
            line = lines.recv() => line,
        };
        let Some(first) = first else { break };
        batch.extend_from_slice(first.as_bytes());
        while batch.len() < WRITE_BATCH {
            match lines.try_recv() {
                Ok(line) => batch.extend_from_slice(line.as_bytes()),
                Err(_) => break,
            }
        }
        let written = tokio::select! {
            biased;
            () = abort.cancelled() => return,
            // A TLS writer holds records until flushed; plain TCP's flush does nothing.
            written = timeout(write_timeout, async { writer.write_all(&batch).await?; writer.flush().await }) => written,
        };
        if !matches!(written, Ok(Ok(()))) {
            return;
        }
        batch.clear();
        if batch.capacity() > WRITE_BATCH * 2 {
            batch = Vec::new();
        }
    }
    let _ = timeout(write_timeout, writer.shutdown()).await;
}

/// Owns the core: feeds it lines, robot replies, robot events and time, and carries out its actions.
async fn state_task<R: RobotPort>(
    config: Arc<GatewayConfig>,
    robot: Arc<R>,
    transcript: Arc<dyn TranscriptSink>,
    mut inputs: mpsc::Receiver<Input>,
    mut stops: mpsc::Receiver<Input>,
    stop: CancellationToken,
) {
    let (reply_tx, mut replies) = mpsc::channel(ROBOT_REPLY_QUEUE);
    let mut shell = Shell {
        core: GatewayCore::new(config.clone()),
        sessions: HashMap::new(),
        cancels: HashMap::new(),
        robot: robot.clone(),
        transcript,
        replies: reply_tx,
        robot_tasks: TaskTracker::new(),
        out: Vec::new(),
    };
    let mut events = robot.events();
    let mut events_open = true;
    let mut alarm = Alarm::default();
    loop {
        alarm.set(shell.core.next_deadline().map(Instant::from_std));
        tokio::select! {
            biased;
            () = stop.cancelled() => break,
            // STOPs first, then what the robot answered (a STOP completes on those), then the other lines.
            Some(input) = stops.recv() => shell.on_input(input),
            Some(reply) = replies.recv() => shell.on_reply(reply),
            input = inputs.recv() => match input {
                Some(input) => shell.on_input(input),
                None => break,
            },
            event = events.recv(), if events_open => match event {
                Ok(event) => shell.core.on_event(event, &*shell.robot, &mut shell.out),
                Err(broadcast::error::RecvError::Lagged(n)) => warn!(lost = n, "robot events lagged"),
                Err(broadcast::error::RecvError::Closed) => events_open = false,
            },
            () = alarm.rung() => {
                shell.core.set_robot_time(shell.robot.robot_time_ns());
                let now = Instant::now().into_std();
                shell.core.check_position(&*shell.robot, now, &mut shell.out);
                shell.core.tick(now, &mut shell.out);
            }
        }
        shell.execute();
    }
    shell.core.shutdown(&mut shell.out);
    shell.execute();
    // By the port's contract a motion's start resolves within the robot timeout and a cancelled motion ends
    // within the cancel timeout; nobody is left to answer them.
    shell.robot_tasks.close();
    let wait = async {
        loop {
            tokio::select! {
                () = shell.robot_tasks.wait() => break,
                Some(_) = replies.recv() => {}
            }
        }
    };
    let _ = timeout(config.cancel_timeout() + config.robot_timeout() + Duration::from_secs(1), wait).await;
}

struct Shell<R> {
    core: GatewayCore,
    sessions: HashMap<SessionId, SessionIo>,
    cancels: HashMap<CommandId, oneshot::Sender<()>>,
    robot: Arc<R>,
    transcript: Arc<dyn TranscriptSink>,
    replies: mpsc::Sender<RobotReply>,
    robot_tasks: TaskTracker,
    out: Vec<Action>,
}

impl<R: RobotPort> Shell<R> {
    fn on_input(&mut self, input: Input) {
        let now = Instant::now().into_std();
        match input {
            Input::Open { peer, certificate, out, abort, reply } => {
                let session = match certificate {
                    Some(certificate) => self.core.open_certified_session(now, peer, certificate, &mut self.out),
                    None => self.core.open_session(now, peer, &mut self.out),
                };
                self.sessions.insert(session, SessionIo { out, abort, handled: 0, early: Vec::new() });
                if reply.send(session).is_err() {
                    self.core.close_session(session, CloseReason::Dropped, now, &mut self.out);
                }
            }
            Input::Line { session, seq, event } => self.on_line(session, seq, event, now),
            Input::Closed { session } => self.core.close_session(session, CloseReason::Dropped, now, &mut self.out),
            Input::Revoked { session } => self.core.close_session(session, CloseReason::Revoked, now, &mut self.out),
        }
    }

    /// Hands the core the session's lines in their order: one that overtook an earlier line of its session (a
    /// STOP) waits for it.
    fn on_line(&mut self, session: SessionId, seq: u64, event: FrameEvent, now: std::time::Instant) {
        let Some(io) = self.sessions.get_mut(&session) else {
            self.core.on_line(session, event, now, &*self.robot, &mut self.out);
            return;
        };
        if seq != io.handled + 1 {
            io.early.push((seq, event));
            return;
        }
        io.handled = seq;
        self.core.on_line(session, event, now, &*self.robot, &mut self.out);
        loop {
            let Some(io) = self.sessions.get_mut(&session) else { return };
            let Some(at) = io.early.iter().position(|(s, _)| *s == io.handled + 1) else { return };
            let (seq, event) = io.early.swap_remove(at);
            io.handled = seq;
            self.core.on_line(session, event, now, &*self.robot, &mut self.out);
        }
    }

    fn on_reply(&mut self, reply: RobotReply) {
        if let RobotReply::MotionFinished { id, .. } = &reply {
            self.cancels.remove(id);
        }
        self.core.on_robot(reply, Instant::now().into_std(), &*self.robot, &mut self.out);
    }

    /// Carries out the core's actions; an overflow found on the way is fed back and carried out too.
    fn execute(&mut self) {
        while !self.out.is_empty() {
            let actions = std::mem::take(&mut self.out);
            let mut overflowed = Vec::new();
            for action in actions {
                match action {
                    Action::Send { session, command, text } => {
                        // A resume token is as good as the session: it is not written down.
                        self.record(session, Direction::Out, command, &rcp_protocol::redact::redact_token(&text));
                        let Some(io) = self.sessions.get(&session) else { continue };
                        match io.out.try_send(text + "\n") {
                            Ok(()) => {}
                            Err(mpsc::error::TrySendError::Full(_)) => overflowed.push(session),
                            Err(mpsc::error::TrySendError::Closed(_)) => {}
                        }
                    }
                    Action::Received { session, command, text } => {
                        self.record(session, Direction::In, Some(command), &text);
                    }
                    Action::Opened { session, peer, subject } => {
                        let text = match subject {
                            Some(subject) => format!("<connection from {peer}, TLS certificate {subject}>"),
                            None => format!("<connection from {peer}>"),
                        };
                        self.record(session, Direction::In, None, &text);
                    }
                    Action::Close { session } => {
                        // Dropping the sender lets the writer flush what is queued and end.
                        self.sessions.remove(&session);
                    }
                    Action::Robot(request) => self.robot_request(request),
                }
            }
            for session in overflowed {
                if let Some(io) = self.sessions.remove(&session) {
                    warn!(session = session.0, "client does not read; dropping it");
                    io.abort.cancel();
                }
                self.core.close_session(session, CloseReason::Overflow, Instant::now().into_std(), &mut self.out);
            }
        }
    }

    fn record(&self, session: SessionId, direction: Direction, command: Option<CommandId>, text: &str) {
        self.transcript.record(TranscriptEntry {
            session: session.0,
            direction,
            command,
            text: text.to_owned(),
            stamp: SystemTime::now(),
        });
    }

    /// Hands a request to the robot in a task of its own. No timer here: every call of the port resolves within
    /// its limit (the [`RobotPort`] contract), and the port is the one that can name what did not answer.
    fn robot_request(&mut self, request: RobotRequest) {
        let robot = self.robot.clone();
        let replies = self.replies.clone();
        match request {
            RobotRequest::StartMotion(goal) => {
                let (cancel_tx, cancel) = oneshot::channel();
                self.cancels.insert(goal.id, cancel_tx);
                self.robot_tasks.spawn(MotionTask { robot, goal, replies, cancel }.run());
            }
            RobotRequest::CancelMotion { id } => {
                if let Some(cancel) = self.cancels.remove(&id) {
                    let _ = cancel.send(());
                }
            }
            RobotRequest::ListStrategies { id, object } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.grab_strategies(object).await;
                    let _ = replies.send(RobotReply::Strategies { id, result }).await;
                });
            }
            RobotRequest::ListDropStrategies { id, object, target } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.drop_strategies(object, target).await;
                    let _ = replies.send(RobotReply::DropStrategies { id, result }).await;
                });
            }
            RobotRequest::GetParam { id, target } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.get_param(target).await;
                    let _ = replies.send(RobotReply::Param { id, result }).await;
                });
            }
            RobotRequest::SetParam { id, target, value } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.set_param(target, value).await;
                    let _ = replies.send(RobotReply::ParamSet { id, result }).await;
                });
            }
            RobotRequest::StopRobot { id } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.stop_all().await;
                    let _ = replies.send(RobotReply::RobotStopped { id, result }).await;
                });
            }
            RobotRequest::SetPose { id, fix } => {
                self.robot_tasks.spawn(async move {
                    let result = robot.set_pose(fix).await;
                    let _ = replies.send(RobotReply::PoseSet { id, result }).await;
                });
            }
        }
    }
}

/// One motion from goal to end, reported to the state task.
struct MotionTask<R> {
    robot: Arc<R>,
    goal: MotionGoal,
    replies: mpsc::Sender<RobotReply>,
    /// Fires when the core cancels the motion; dropped by the state task once the motion has finished.
    cancel: oneshot::Receiver<()>,
}

impl<R: RobotPort> MotionTask<R> {
    /// A cancel that arrives before the goal is accepted is applied right after: the goal request is never
    /// abandoned half-way, so no goal keeps running unseen. A cancelled motion ends within the cancel timeout by
    /// the port's contract, so the loop only waits for that end.
    async fn run(self) {
        let MotionTask { robot, goal, replies, mut cancel } = self;
        let id = goal.id;
        let mut handle = match robot.start_motion(goal).await {
            Ok(handle) => handle,
            Err(e) => {
                let _ = replies.send(RobotReply::MotionFinished { id, outcome: Err(e) }).await;
                return;
            }
        };
        let _ = replies.send(RobotReply::MotionAccepted { id }).await;
        let mut cancel_open = true;
        let outcome = loop {
            tokio::select! {
                event = handle.next() => match event {
                    MotionEvent::Feedback(feedback) => {
                        // Progress is advisory: a full queue drops it rather than delaying the motion's end.
                        let _ = replies.try_send(RobotReply::MotionFeedback { id, feedback });
                    }
                    MotionEvent::Finished(outcome) => break outcome,
                },
                asked = &mut cancel, if cancel_open => {
                    cancel_open = false;
                    // Err means the state task dropped the sender: the motion finished or the gateway is gone.
                    if asked.is_ok() {
                        handle.cancel();
                    }
                }
            }
        };
        let _ = replies.send(RobotReply::MotionFinished { id, outcome }).await;
    }
}

/// The core's next deadline as one timer, reset only when the deadline moves; unset, it never fires.
#[derive(Debug, Default)]
struct Alarm {
    sleep: Option<Pin<Box<Sleep>>>,
    at: Option<Instant>,
}

impl Alarm {
    fn set(&mut self, at: Option<Instant>) {
        if at == self.at {
            return;
        }
        self.at = at;
        if let Some(at) = at {
            match &mut self.sleep {
                Some(sleep) => sleep.as_mut().reset(at),
                None => self.sleep = Some(Box::pin(sleep_until(at))),
            }
        }
    }

    /// Resolves at the deadline set, and unsets it.
    async fn rung(&mut self) {
        match (&mut self.sleep, self.at) {
            (Some(sleep), Some(_)) => {
                sleep.as_mut().await;
                self.at = None;
            }
            _ => std::future::pending().await,
        }
    }
}
