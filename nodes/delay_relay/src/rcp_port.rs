//! The delayed RCP port: a TCP proxy to the gateway whose two directions go through the link model.
//!
//! Each connection owns one [`Link`] per direction, driven by tokio time (so tests run it under
//! `tokio::time::pause`) on the relay's [`LinkClock`]. Lines are the unit: a client line reaches the gateway after the uplink
//! delay, a gateway line reaches the client after the downlink delay, in order, held through
//! outages. A closed side is part of the stream too: it is passed on after the lines before it.
//! The relay speaks for itself only in lines beginning `KO LINK`, sent at once to the client.
//!
//! The TLS port ([`Framing::Bytes`]) delays the bytes of a TLS connection to the gateway's TLS port without
//! reading them: chunks instead of lines, never a loss (a lost chunk would break the TLS stream), and, since
//! nothing can be said inside someone else's TLS stream, a refusal closes the connection instead of a `KO LINK`
//! line. The certificate check stays end to end, between the operator and the gateway.

use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch, Semaphore};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn, Instrument};

use crate::clock::LinkClock;
use crate::config::RcpPortConfig;
use crate::link::{DropReason, Link, LinkParams, Submitted, TopicId};
use crate::store::StoreConfig;

/// The only "topic" of an RCP stream: one ordered byte stream per direction.
const STREAM: TopicId = TopicId(0);
/// First byte of a held item: a line, or the end of the stream.
const TAG_DATA: u8 = 0;
const TAG_EOF: u8 = 1;
/// Lines read ahead of the link per side (the link's byte bound is what matters).
const READ_AHEAD_LINES: usize = 64;
/// How much of a refused line the error repeats.
const PREVIEW_BYTES: usize = 40;

/// What the port's streams are cut into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// RCP lines, and the relay's own `KO LINK` lines in band.
    Lines,
    /// Opaque bytes (TLS), in chunks of at most `max_line_bytes`.
    Bytes,
}

/// The live settings of both directions and the clock their time counts in (a wall clock's epoch is a
/// `tokio::time::Instant` made std, so paused tokio time drives it).
#[derive(Debug, Clone)]
pub struct LinkSettings {
    pub uplink: watch::Receiver<LinkParams>,
    pub downlink: watch::Receiver<LinkParams>,
    pub clock: LinkClock,
    pub seed: u64,
}

/// The port could not be served.
#[derive(Debug, thiserror::Error)]
pub enum RcpPortError {
    #[error("binding {addr}: {source}")]
    Bind { addr: std::net::SocketAddr, source: std::io::Error },
}

/// Binds the configured address.
pub async fn bind(config: &RcpPortConfig) -> Result<TcpListener, RcpPortError> {
    TcpListener::bind(config.listen).await.map_err(|source| RcpPortError::Bind { addr: config.listen, source })
}

/// Serves connections on `listener` until `shutdown`.
pub async fn serve(
    listener: TcpListener,
    config: RcpPortConfig,
    framing: Framing,
    links: LinkSettings,
    shutdown: CancellationToken,
) {
    let slots = Arc::new(Semaphore::new(config.max_connections));
    let mut next_id: u64 = 0;
    match framing {
        Framing::Lines => info!(addr = ?listener.local_addr().ok(), gateway = %config.gateway, "delayed RCP port listening"),
        Framing::Bytes => info!(addr = ?listener.local_addr().ok(), gateway = %config.gateway, "delayed RCP TLS port listening"),
    }
    loop {
        let accepted = tokio::select! {
            () = shutdown.cancelled() => break,
            a = listener.accept() => a,
        };
        let (mut client, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // Out of descriptors and the like: wait a little rather than spin.
                warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        next_id += 1;
        let Ok(permit) = Arc::clone(&slots).try_acquire_owned() else {
            if framing == Framing::Lines {
                let line = format!("KO LINK BUSY {} connections already open\n", config.max_connections);
                let _ = client.write_all(line.as_bytes()).await;
            } else {
                info!(%peer, max = config.max_connections, "TLS connection refused: every slot is taken");
            }
            continue;
        };
        let (config, links, shutdown) = (config.clone(), links.clone(), shutdown.clone());
        let span = tracing::info_span!("rcp_link", conn = next_id, %peer);
        tokio::spawn(
            async move {
                connection(client, &config, framing, links, next_id, &shutdown).await;
                drop(permit);
            }
            .instrument(span),
        );
    }
}

fn effective(params: &LinkParams, config: &RcpPortConfig, framing: Framing) -> LinkParams {
    let mut p = params.clone();
    if !config.apply_loss || framing == Framing::Bytes {
        p.loss = 0.0;
    }
    p
}

async fn connection(
    mut client: TcpStream,
    config: &RcpPortConfig,
    framing: Framing,
    mut links: LinkSettings,
    id: u64,
    shutdown: &CancellationToken,
) {
    let gateway = match tokio::time::timeout(
        Duration::from_secs_f64(config.connect_timeout_s),
        TcpStream::connect(config.gateway),
    )
    .await
    {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            if framing == Framing::Lines {
                let line = format!("KO LINK GATEWAY_UNREACHABLE the gateway at {} refused: {e}\n", config.gateway);
                let _ = client.write_all(line.as_bytes()).await;
            }
            info!(error = %e, "gateway unreachable");
            return;
        }
        Err(_) => {
            let line = format!(
                "KO LINK GATEWAY_UNREACHABLE no answer from the gateway at {} within {} s\n",
                config.gateway, config.connect_timeout_s
            );
            if framing == Framing::Lines {
                let _ = client.write_all(line.as_bytes()).await;
            }
            info!("gateway connect timed out");
            return;
        }
    };
    let _ = client.set_nodelay(true);
    let _ = gateway.set_nodelay(true);
    // The store is a safety net only: the byte bound is checked before each submit, so the end
    // of stream always has room.
    let store = StoreConfig::memory_only(config.buffer_bytes.saturating_add(64), usize::MAX);
    let seed = links.seed.wrapping_add(id.wrapping_mul(2));
    let up = Link::new(effective(&links.uplink.borrow_and_update(), config, framing), store.clone(), seed);
    let down = Link::new(effective(&links.downlink.borrow_and_update(), config, framing), store, seed + 1);
    let (Ok(up), Ok(down)) = (up, down) else {
        let _ = client.write_all(b"KO LINK INTERNAL link parameters refused\n").await;
        return;
    };
    let (client_r, client_w) = client.into_split();
    let (gateway_r, gateway_w) = gateway.into_split();
    let (client_tx, client_rx) = mpsc::channel(READ_AHEAD_LINES);
    let (gateway_tx, gateway_rx) = mpsc::channel(READ_AHEAD_LINES);
    let readers = match framing {
        Framing::Lines => [
            tokio::spawn(read_lines(client_r, config.max_line_bytes, client_tx)),
            tokio::spawn(read_lines(gateway_r, config.max_line_bytes, gateway_tx)),
        ],
        Framing::Bytes => [
            tokio::spawn(read_chunks(client_r, config.max_line_bytes, client_tx)),
            tokio::spawn(read_chunks(gateway_r, config.max_line_bytes, gateway_tx)),
        ],
    };
    let mut proxy = Proxy {
        up,
        down,
        client_w,
        gateway_w,
        buffer_bytes: config.buffer_bytes,
        clock: links.clock.clone(),
        framing,
        write_timeout: Duration::from_secs_f64(config.write_timeout_s),
        idle_timeout: Duration::from_secs_f64(config.idle_timeout_s),
        last_activity: Instant::now(),
    };
    proxy.run(client_rx, gateway_rx, &mut links, config, shutdown).await;
    for r in readers {
        r.abort();
    }
    debug!("connection closed");
}

struct Proxy<W1, W2> {
    up: Link,
    down: Link,
    client_w: W1,
    gateway_w: W2,
    buffer_bytes: u64,
    clock: LinkClock,
    framing: Framing,
    write_timeout: Duration,
    idle_timeout: Duration,
    /// The last byte read from either side.
    last_activity: Instant,
}

/// Why a write to one side gave up.
#[derive(Debug)]
enum WriteFailed {
    Io(std::io::Error),
    Timeout,
}

/// Writes all of `bytes` within `limit`.
async fn write_within<W: AsyncWrite + Unpin>(w: &mut W, bytes: &[u8], limit: Duration) -> Result<(), WriteFailed> {
    match tokio::time::timeout(limit, w.write_all(bytes)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(WriteFailed::Io(e)),
        Err(_) => Err(WriteFailed::Timeout),
    }
}

impl<W1: AsyncWrite + Unpin, W2: AsyncWrite + Unpin> Proxy<W1, W2> {
    fn now(&self) -> Duration {
        self.clock.at(Instant::now().into_std())
    }

    async fn run(
        &mut self,
        mut client_rx: mpsc::Receiver<Vec<u8>>,
        mut gateway_rx: mpsc::Receiver<Vec<u8>>,
        links: &mut LinkSettings,
        config: &RcpPortConfig,
        shutdown: &CancellationToken,
    ) {
        let (mut client_open, mut gateway_open) = (true, true);
        let (mut up_watch, mut down_watch) = (true, true);
        loop {
            let deadline = match (self.up.next_deadline(), self.down.next_deadline()) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            let wake = async {
                match deadline {
                    Some(d) => tokio::time::sleep(self.clock.wait(d, Instant::now().into_std())).await,
                    None => std::future::pending().await,
                }
            };
            // Nothing held on the link and nothing read for the idle timeout: a half-open peer, closed.
            let idle_at = self.last_activity + self.idle_timeout;
            let idle = async {
                if deadline.is_none() {
                    tokio::time::sleep_until(idle_at).await
                } else {
                    std::future::pending().await
                }
            };
            tokio::select! {
                () = shutdown.cancelled() => return,
                () = idle => {
                    info!(idle_s = self.idle_timeout.as_secs_f64(), "no byte either way for the idle timeout: closing");
                    let _ = self.client_w.shutdown().await;
                    let _ = self.gateway_w.shutdown().await;
                    return;
                }
                line = client_rx.recv(), if client_open => match line {
                    Some(line) => {
                        self.last_activity = Instant::now();
                        if self.submit_up(line).await.is_break() { return }
                    }
                    None => {
                        client_open = false;
                        let now = self.now();
                        self.up.submit(now, STREAM, &[TAG_EOF]);
                    }
                },
                line = gateway_rx.recv(), if gateway_open => match line {
                    Some(line) => {
                        self.last_activity = Instant::now();
                        if self.submit_down(line).await.is_break() { return }
                    }
                    None => {
                        gateway_open = false;
                        let now = self.now();
                        self.down.submit(now, STREAM, &[TAG_EOF]);
                    }
                },
                changed = links.uplink.changed(), if up_watch => match changed {
                    Ok(()) => {
                        let p = effective(&links.uplink.borrow_and_update(), config, self.framing);
                        if let Err(e) = self.up.set_params(p) { warn!(error = %e, "uplink change refused"); }
                    }
                    Err(_) => up_watch = false,
                },
                changed = links.downlink.changed(), if down_watch => match changed {
                    Ok(()) => {
                        let p = effective(&links.downlink.borrow_and_update(), config, self.framing);
                        if let Err(e) = self.down.set_params(p) { warn!(error = %e, "downlink change refused"); }
                    }
                    Err(_) => down_watch = false,
                },
                () = wake => {}
            }
            if self.release_due().await.is_break() {
                return;
            }
        }
    }

    /// The relay's own word to the client: a `KO LINK` line, or, inside a TLS stream where it cannot speak, the
    /// end of the connection (`Break`).
    async fn refuse(&mut self, line: String) -> std::ops::ControlFlow<()> {
        match self.framing {
            Framing::Lines => {
                if write_within(&mut self.client_w, line.as_bytes(), self.write_timeout).await.is_err() {
                    warn!("the client takes no bytes: closing");
                    return std::ops::ControlFlow::Break(());
                }
                std::ops::ControlFlow::Continue(())
            }
            Framing::Bytes => {
                let reason = line.split(';').next().unwrap_or_default();
                warn!(reason, "closing the TLS connection: the link cannot carry its bytes");
                std::ops::ControlFlow::Break(())
            }
        }
    }

    async fn submit_up(&mut self, line: Vec<u8>) -> std::ops::ControlFlow<()> {
        let held = self.up.stats().held_bytes;
        let refusal = if held + line.len() as u64 + 1 > self.buffer_bytes {
            Some(format!(
                "KO LINK BUFFER_FULL uplink holds {held} bytes (limit {}); line not sent: {}\n",
                self.buffer_bytes,
                preview(&line)
            ))
        } else {
            let now = self.now();
            match self.up.submit(now, STREAM, &tagged(&line)) {
                Submitted::Dropped(DropReason::NeverUp) => {
                    Some(format!("KO LINK DOWN the uplink never comes back up; line not sent: {}\n", preview(&line)))
                }
                Submitted::Dropped(DropReason::Overflow | DropReason::SpillFailed) => {
                    Some(format!("KO LINK BUFFER_FULL uplink; line not sent: {}\n", preview(&line)))
                }
                // A configured loss is silent: that is what a lossy link does.
                Submitted::Dropped(DropReason::Loss) | Submitted::Scheduled { .. } => None,
            }
        };
        match refusal {
            Some(r) => self.refuse(r).await,
            None => std::ops::ControlFlow::Continue(()),
        }
    }

    async fn submit_down(&mut self, line: Vec<u8>) -> std::ops::ControlFlow<()> {
        let held = self.down.stats().held_bytes;
        let full = held + line.len() as u64 + 1 > self.buffer_bytes;
        let now = self.now();
        let outcome = if full { None } else { Some(self.down.submit(now, STREAM, &tagged(&line))) };
        if matches!(
            outcome,
            None | Some(Submitted::Dropped(DropReason::Overflow | DropReason::SpillFailed | DropReason::NeverUp))
        ) {
            let r = format!(
                "KO LINK BUFFER_FULL downlink holds {held} bytes (limit {}); a line from the robot was dropped: {}\n",
                self.buffer_bytes,
                preview(&line)
            );
            return self.refuse(r).await;
        }
        std::ops::ControlFlow::Continue(())
    }

    /// Writes out what is due; `Break` once the gateway's end of stream reached the client.
    async fn release_due(&mut self) -> std::ops::ControlFlow<()> {
        let now = self.now();
        for d in self.up.poll_due(now) {
            let result = match d.bytes.split_first() {
                Some((&TAG_DATA, line)) => write_within(&mut self.gateway_w, line, self.write_timeout).await,
                _ => self.gateway_w.shutdown().await.map_err(WriteFailed::Io),
            };
            match result {
                Ok(()) => {}
                // The gateway side's reader sees the close and passes it down the link.
                Err(WriteFailed::Io(e)) => debug!(error = %e, "writing to the gateway failed"),
                Err(WriteFailed::Timeout) => {
                    warn!(timeout_s = self.write_timeout.as_secs_f64(), "the gateway takes no bytes: closing");
                    return std::ops::ControlFlow::Break(());
                }
            }
        }
        for d in self.down.poll_due(now) {
            match d.bytes.split_first() {
                Some((&TAG_DATA, line)) => {
                    match write_within(&mut self.client_w, line, self.write_timeout).await {
                        Ok(()) => {}
                        Err(WriteFailed::Timeout) => {
                            warn!(timeout_s = self.write_timeout.as_secs_f64(), "the client takes no bytes: dropping it");
                            return std::ops::ControlFlow::Break(());
                        }
                        Err(WriteFailed::Io(_)) => return std::ops::ControlFlow::Break(()),
                    }
                }
                _ => {
                    let _ = self.client_w.shutdown().await;
                    return std::ops::ControlFlow::Break(());
                }
            }
        }
        std::ops::ControlFlow::Continue(())
    }
}

fn tagged(line: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(line.len() + 1);
    v.push(TAG_DATA);
    v.extend_from_slice(line);
    v
}

/// A refused line as its refusal quotes it: its first bytes, then its client tag when the start does not end
/// with it, so that the refusal ends with the line's tag as every reply to a tagged line does.
fn preview(line: &[u8]) -> String {
    let text = String::from_utf8_lossy(&line[..line.len().min(PREVIEW_BYTES)]);
    let text = text.trim_end();
    match rcp_protocol::split_tag(line) {
        Ok((_, Some(tag))) if !text.ends_with(&format!(" {tag}")) => format!("{text} {tag}"),
        _ => text.to_owned(),
    }
}

/// Reads whatever comes, in chunks of at most `max` bytes, until end of stream.
async fn read_chunks<R: AsyncRead + Unpin>(mut r: R, max: usize, tx: mpsc::Sender<Vec<u8>>) {
    let mut chunk = vec![0u8; max.max(1)];
    loop {
        match r.read(&mut chunk).await {
            Ok(n) if n > 0 => {
                if tx.send(chunk[..n].to_vec()).await.is_err() {
                    return;
                }
            }
            _ => return,
        }
    }
}

/// Reads lines of at most `max` bytes (a longer one goes in pieces) until end of stream.
async fn read_lines<R: AsyncRead + Unpin>(r: R, max: usize, tx: mpsc::Sender<Vec<u8>>) {
    let mut r = BufReader::new(r);
    let mut line = Vec::new();
    loop {
        let buf = match r.fill_buf().await {
            Ok(b) if !b.is_empty() => b,
            _ => break,
        };
        let window = &buf[..buf.len().min(max - line.len())];
        let (used, complete) = match window.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (window.len(), line.len() + window.len() >= max),
        };
        line.extend_from_slice(&window[..used]);
        r.consume(used);
        if complete && tx.send(std::mem::take(&mut line)).await.is_err() {
            return;
        }
    }
    if !line.is_empty() {
        let _ = tx.send(line).await;
    }
}

#[cfg(test)]
mod tests {
    use super::preview;

    #[test]
    fn a_refusal_quotes_the_lines_start_and_ends_with_its_tag() {
        assert_eq!(preview(b"MOVE HEAD UP 10 DEGREES #h1"), "MOVE HEAD UP 10 DEGREES #h1");
        let long = format!("SET step_length 0.04 {} #set-7", "x".repeat(60));
        let quoted = preview(long.as_bytes());
        assert!(quoted.starts_with("SET step_length 0.04 xxx") && quoted.ends_with("x #set-7"), "{quoted}");
        assert_eq!(preview(b"QUERY POSITION\r"), "QUERY POSITION");
    }
}
