//! TLS over a blocking `TcpStream` for clients that read on one thread and write on another (the `rcp`
//! console): one rustls connection behind a mutex, the socket read outside it, so a reader waiting for the
//! gateway never holds up a STOP being written.

use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use rustls::pki_types::ServerName;
use rustls::{ClientConfig, ClientConnection};

#[derive(Debug)]
struct Shared {
    tls: Mutex<ClientConnection>,
    sock: TcpStream,
}

impl Shared {
    fn tls(&self) -> MutexGuard<'_, ClientConnection> {
        // A thread that panicked mid-record leaves a connection nobody can trust: its error shows on next use.
        self.tls.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Sends whatever rustls has queued (records, alerts, key updates).
    fn flush_tls(&self, tls: &mut ClientConnection) -> io::Result<()> {
        while tls.wants_write() {
            tls.write_tls(&mut &self.sock)?;
        }
        Ok(())
    }
}

/// The reading half.
#[derive(Debug)]
pub struct TlsReader(Arc<Shared>);

/// The writing half.
#[derive(Debug)]
pub struct TlsWriter(Arc<Shared>);

/// Runs the handshake on `sock` within `timeout` (the server's certificate checked against `name`), and splits
/// the connection. A server that refuses the client's certificate says so on the first read (TLS 1.3).
pub fn connect(
    mut sock: TcpStream,
    config: Arc<ClientConfig>,
    name: ServerName<'static>,
    timeout: Duration,
) -> io::Result<(TlsReader, TlsWriter)> {
    let mut tls = ClientConnection::new(config, name).map_err(io::Error::other)?;
    sock.set_read_timeout(Some(timeout))?;
    sock.set_write_timeout(Some(timeout))?;
    while tls.is_handshaking() {
        tls.complete_io(&mut sock).map_err(|e| match e.kind() {
            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
                io::Error::new(io::ErrorKind::TimedOut, format!("no TLS handshake within {} s", timeout.as_secs_f64()))
            }
            _ => e,
        })?;
    }
    sock.set_read_timeout(None)?;
    sock.set_write_timeout(None)?;
    let shared = Arc::new(Shared { tls: Mutex::new(tls), sock });
    Ok((TlsReader(shared.clone()), TlsWriter(shared)))
}

impl Read for TlsReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut chunk = [0u8; 16 * 1024];
        loop {
            {
                let mut tls = self.0.tls();
                match tls.reader().read(buf) {
                    Ok(n) => return Ok(n),
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                    Err(e) => return Err(e),
                }
            }
            let n = (&self.0.sock).read(&mut chunk)?;
            let mut tls = self.0.tls();
            let mut bytes = &chunk[..n];
            if n == 0 {
                // End of the socket: rustls tells a clean close_notify from a cut connection.
                tls.read_tls(&mut bytes)?;
            }
            while !bytes.is_empty() {
                tls.read_tls(&mut bytes)?;
                tls.process_new_packets().map_err(io::Error::other)?;
            }
            self.0.flush_tls(&mut tls)?;
            if n == 0 {
                return match tls.reader().read(buf) {
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(0),
                    other => other,
                };
            }
        }
    }
}

impl Write for TlsWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut tls = self.0.tls();
        tls.writer().write_all(buf)?;
        self.0.flush_tls(&mut tls)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        let mut tls = self.0.tls();
        self.0.flush_tls(&mut tls)
    }
}

impl TlsWriter {
    /// Sends close_notify and shuts the socket down both ways, which ends the reader too.
    pub fn close(&self) {
        {
            let mut tls = self.0.tls();
            tls.send_close_notify();
            let _ = self.0.flush_tls(&mut tls);
        }
        let _ = self.0.sock.shutdown(std::net::Shutdown::Both);
    }
}
