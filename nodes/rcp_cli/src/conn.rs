//! The TCP connection to the gateway (or the relay's delayed port): connect with a timeout, TLS when asked
//! (the gateway's TLS port, or the relay's delayed TLS port), then a reader thread that turns the byte stream
//! into lines (bounded by the framer) and hands them over a channel.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::mpsc;
use std::time::Duration;

use rcp_protocol::{FrameEvent, LineFramer};

/// Gateway lines are short; anything far longer is a wrong peer, cut rather than buffered without end.
pub const MAX_SERVER_LINE_BYTES: usize = 64 * 1024;

#[derive(Debug, thiserror::Error)]
pub enum ConnError {
    #[error("cannot resolve {addr}: {source}")]
    Resolve {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{addr} resolves to no address")]
    NoAddress { addr: String },
    #[error("cannot connect to {addr}: {source}")]
    Connect {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("TLS: {0}")]
    TlsFiles(#[from] rcp_tls::TlsError),
    #[error("TLS with {addr}: {source}")]
    Tls {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("sending to the gateway: {source}")]
    Send {
        #[source]
        source: std::io::Error,
    },
}

/// What the reader thread reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServerEvent {
    Line(String),
    /// The peer sent a line over [`MAX_SERVER_LINE_BYTES`]; it was dropped.
    Overlong,
    /// The connection ended (`None`: closed by the peer).
    Closed(Option<String>),
}

/// How to speak TLS to the gateway.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsOptions {
    /// The CA, and the client's own certificate and key for a gateway that asks for one.
    pub files: rcp_tls::ClientFiles,
    /// The name the gateway's certificate must carry; default: the host of the address.
    pub server_name: Option<String>,
}

#[derive(Debug)]
enum Writer {
    Plain(TcpStream),
    Tls(rcp_tls::blocking::TlsWriter),
}

/// The sending half; the receiving half runs on its own thread.
#[derive(Debug)]
pub struct Connection {
    stream: Writer,
    pub peer: SocketAddr,
}

impl Connection {
    /// Connects to `addr` (`host:port`) within `timeout`, and starts the reader that sends to `events`.
    pub fn open<E: From<ServerEvent> + Send + 'static>(addr: &str, timeout: Duration, events: mpsc::Sender<E>) -> Result<Self, ConnError> {
        Self::open_with(addr, timeout, None, events)
    }

    /// As [`open`](Self::open), over TLS when `tls` is given (the handshake within the same `timeout`).
    pub fn open_with<E: From<ServerEvent> + Send + 'static>(
        addr: &str,
        timeout: Duration,
        tls: Option<&TlsOptions>,
        events: mpsc::Sender<E>,
    ) -> Result<Self, ConnError> {
        // Files first: a wrong path is the error, not whatever the network says.
        let config = tls.map(|t| t.files.config()).transpose()?;
        let addrs: Vec<SocketAddr> = addr.to_socket_addrs().map_err(|source| ConnError::Resolve { addr: addr.to_owned(), source })?.collect();
        let mut last = None;
        for a in &addrs {
            match TcpStream::connect_timeout(a, timeout) {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    let (reader, writer): (Box<dyn Read + Send>, Writer) = match (&config, tls) {
                        (Some(config), Some(tls)) => {
                            let host = tls.server_name.clone().unwrap_or_else(|| host_of(addr).to_owned());
                            let name = rcp_tls::server_name(&host)?;
                            let (r, w) = rcp_tls::blocking::connect(stream, config.clone(), name, timeout)
                                .map_err(|source| ConnError::Tls { addr: *a, source })?;
                            (Box::new(r), Writer::Tls(w))
                        }
                        _ => {
                            let reader = stream.try_clone().map_err(|source| ConnError::Connect { addr: *a, source })?;
                            (Box::new(reader), Writer::Plain(stream))
                        }
                    };
                    std::thread::Builder::new()
                        .name("rcp-reader".into())
                        .spawn(move || read_lines(reader, events))
                        .map_err(|source| ConnError::Connect { addr: *a, source })?;
                    return Ok(Self { stream: writer, peer: *a });
                }
                Err(source) => last = Some(ConnError::Connect { addr: *a, source }),
            }
        }
        Err(last.unwrap_or(ConnError::NoAddress { addr: addr.to_owned() }))
    }

    /// Sends one line (its terminator added here).
    pub fn send_line(&mut self, line: &str) -> Result<(), ConnError> {
        let mut bytes = Vec::with_capacity(line.len() + 1);
        bytes.extend_from_slice(line.as_bytes());
        bytes.push(b'\n');
        let sent = match &mut self.stream {
            Writer::Plain(stream) => stream.write_all(&bytes),
            Writer::Tls(tls) => tls.write_all(&bytes),
        };
        sent.map_err(|source| ConnError::Send { source })
    }

    /// Closes both directions, which also ends the reader thread.
    pub fn close(&self) {
        match &self.stream {
            Writer::Plain(stream) => {
                let _ = stream.shutdown(std::net::Shutdown::Both);
            }
            Writer::Tls(tls) => tls.close(),
        }
    }
}

/// The host of `host:port` (brackets of an IPv6 address kept; `server_name` drops them).
fn host_of(addr: &str) -> &str {
    addr.rsplit_once(':').map_or(addr, |(host, _)| host)
}

fn read_lines<E: From<ServerEvent>>(mut stream: Box<dyn Read + Send>, events: mpsc::Sender<E>) {
    let mut framer = LineFramer::new(MAX_SERVER_LINE_BYTES);
    let mut buf = [0u8; 8192];
    loop {
        let n = match stream.read(&mut buf) {
            Ok(0) => {
                let _ = events.send(ServerEvent::Closed(None).into());
                return;
            }
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                let _ = events.send(ServerEvent::Closed(Some(e.to_string())).into());
                return;
            }
        };
        framer.push(&buf[..n]);
        while let Some(ev) = framer.next_event() {
            let ev = match ev {
                FrameEvent::Line(bytes) => ServerEvent::Line(String::from_utf8_lossy(&bytes).into_owned()),
                FrameEvent::Overlong { .. } => ServerEvent::Overlong,
            };
            if events.send(ev.into()).is_err() {
                return;
            }
        }
    }
}
