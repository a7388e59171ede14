//! The delayed RCP port over real TCP: a fake gateway behind it, a client in front, tokio time paused
//! (so release times are exact) except in the one real-time test.

use std::net::SocketAddr;
use std::time::Duration;

use delay_relay::clock::LinkClock;
use delay_relay::config::RcpPortConfig;
use delay_relay::rcp_port::{serve, Framing, LinkSettings};
use delay_relay::{LinkParams, OutageWindow};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::time::{timeout, Instant};
use tokio_util::sync::CancellationToken;

/// Long enough for anything the tests wait for, in virtual or real time.
const PATIENCE: Duration = Duration::from_secs(120);

/// A gateway stand-in: greets, then answers every line with `OK COMMAND <n> COMPLETED <line>`.
async fn fake_gateway() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind gateway");
    let addr = listener.local_addr().expect("gateway addr");
    tokio::spawn(async move {
        while let Ok((sock, _)) = listener.accept().await {
            // No Nagle anywhere: with time paused, a kernel-held segment would let the clock jump.
            let _ = sock.set_nodelay(true);
            tokio::spawn(async move {
                let (r, mut w) = sock.into_split();
                let mut lines = BufReader::new(r).lines();
                let _ = w.write_all(b"OK RCP fake gateway\n").await;
                let mut n = 0;
                while let Ok(Some(line)) = lines.next_line().await {
                    n += 1;
                    let _ = w.write_all(format!("OK COMMAND {n} COMPLETED {line}\n").as_bytes()).await;
                }
            });
        }
    });
    addr
}

struct Port {
    addr: SocketAddr,
    uplink: watch::Sender<LinkParams>,
    _downlink: watch::Sender<LinkParams>,
    shutdown: CancellationToken,
}

async fn start_port(gateway: SocketAddr, up: LinkParams, down: LinkParams, tweak: impl FnOnce(&mut RcpPortConfig)) -> Port {
    start_port_framed(gateway, up, down, Framing::Lines, tweak).await
}

async fn start_port_framed(
    gateway: SocketAddr,
    up: LinkParams,
    down: LinkParams,
    framing: Framing,
    tweak: impl FnOnce(&mut RcpPortConfig),
) -> Port {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind port");
    let addr = listener.local_addr().expect("port addr");
    let mut config = RcpPortConfig { listen: addr, gateway, ..RcpPortConfig::default() };
    tweak(&mut config);
    let (uplink, up_rx) = watch::channel(up);
    let (downlink, down_rx) = watch::channel(down);
    let shutdown = CancellationToken::new();
    let links = LinkSettings { uplink: up_rx, downlink: down_rx, clock: LinkClock::wall(Instant::now().into_std()), seed: 1 };
    tokio::spawn(serve(listener, config, framing, links, shutdown.clone()));
    Port { addr, uplink, _downlink: downlink, shutdown }
}

fn delay(s: f64) -> LinkParams {
    LinkParams { delay_s: s, ..LinkParams::default() }
}

struct Client {
    lines: tokio::io::Lines<BufReader<OwnedReadHalf>>,
    w: OwnedWriteHalf,
}

impl Client {
    async fn connect(addr: SocketAddr) -> Self {
        let sock = TcpStream::connect(addr).await.expect("connect to the delayed port");
        sock.set_nodelay(true).expect("nodelay");
        let (r, w) = sock.into_split();
        Self { lines: BufReader::new(r).lines(), w }
    }

    async fn send(&mut self, line: &str) {
        self.w.write_all(format!("{line}\n").as_bytes()).await.expect("send");
    }

    async fn line(&mut self, what: &str) -> String {
        match timeout(PATIENCE, self.lines.next_line()).await {
            Ok(Ok(Some(l))) => l,
            Ok(Ok(None)) => panic!("connection closed while waiting for {what}"),
            Ok(Err(e)) => panic!("read error while waiting for {what}: {e}"),
            Err(_) => panic!("timed out waiting for {what}"),
        }
    }
}

#[tokio::test(start_paused = true)]
async fn reply_to_a_query_takes_twice_the_delay() {
    let port = start_port(fake_gateway().await, delay(2.0), delay(2.0), |_| {}).await;
    let t0 = Instant::now();
    let mut c = Client::connect(port.addr).await;
    let greeting = c.line("the greeting").await;
    assert!(greeting.starts_with("OK RCP"), "{greeting}");
    // The greeting only crossed the downlink.
    assert_eq!(t0.elapsed().as_millis(), 2000);
    let sent = Instant::now();
    c.send("QUERY POSITION").await;
    let reply = c.line("the reply").await;
    assert_eq!(reply, "OK COMMAND 1 COMPLETED QUERY POSITION");
    let rtt = sent.elapsed();
    assert!(rtt >= Duration::from_secs(4), "reply after {rtt:?}, before 2 x delay");
    assert!(rtt < Duration::from_millis(4010), "reply after {rtt:?}");
    port.shutdown.cancel();
}

/// When a message sent at `t` s comes out of a link with a 2 s delay that is down from 3 s to 8 s.
fn through_link(t: f64) -> f64 {
    if (3.0..8.0).contains(&t) {
        8.0 + 2.0
    } else {
        t + 2.0
    }
}

#[tokio::test(start_paused = true)]
async fn nothing_is_lost_across_an_outage() {
    // Both directions down from 3 s to 8 s after start (5 s); a line every 0.5 s for 10 s.
    let outage = OutageWindow { start_s: 3.0, duration_s: 5.0, period_s: None };
    let p = LinkParams { delay_s: 2.0, outages: vec![outage], ..LinkParams::default() };
    let epoch = Instant::now();
    let port = start_port(fake_gateway().await, p.clone(), p, |_| {}).await;
    let Client { mut lines, mut w } = Client::connect(port.addr).await;
    let n = 20;
    let greeting = timeout(PATIENCE, lines.next_line()).await.expect("greeting in time").expect("read");
    assert!(greeting.is_some_and(|g| g.starts_with("OK RCP")));
    let reader = tokio::spawn(async move {
        let mut got = Vec::new();
        for _ in 0..n {
            match timeout(PATIENCE, lines.next_line()).await {
                Ok(Ok(Some(l))) => got.push((epoch.elapsed().as_secs_f64(), l)),
                _ => break,
            }
        }
        got
    });
    let mut sent_at = Vec::new();
    for i in 0..n {
        sent_at.push(epoch.elapsed().as_secs_f64());
        w.write_all(format!("LINE {i}\n").as_bytes()).await.expect("send");
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let got = timeout(PATIENCE, reader).await.expect("replies in time").expect("reader task");
    let texts: Vec<&str> = got.iter().map(|(_, l)| l.as_str()).collect();
    let expected: Vec<String> = (0..n).map(|i| format!("OK COMMAND {} COMPLETED LINE {i}", i + 1)).collect();
    assert_eq!(texts, expected, "every line answered, in order");
    let mut held = 0;
    for ((at, _), sent) in got.iter().zip(&sent_at) {
        let want = through_link(through_link(*sent));
        assert!((at - want).abs() < 0.005, "line sent at {sent:.3} s answered at {at:.3} s, expected {want:.3} s");
        held += usize::from((3.0..8.0).contains(sent));
    }
    assert!(held >= 9, "only {held} lines were sent during the outage");
    port.shutdown.cancel();
}

#[tokio::test(start_paused = true)]
async fn a_delay_change_applies_to_later_lines_and_keeps_order() {
    let port = start_port(fake_gateway().await, delay(3.0), delay(0.0), |_| {}).await;
    let mut c = Client::connect(port.addr).await;
    let _ = c.line("the greeting").await;
    let t0 = Instant::now();
    c.send("FIRST").await;
    // Let the relay take the line in before the change.
    tokio::time::sleep(Duration::from_millis(100)).await;
    // Shorter uplink delay from now on: the second line may not overtake the first.
    port.uplink.send_replace(delay(0.5));
    tokio::time::sleep(Duration::from_millis(100)).await;
    c.send("SECOND").await;
    assert_eq!(c.line("first reply").await, "OK COMMAND 1 COMPLETED FIRST");
    assert_eq!(t0.elapsed().as_millis(), 3000);
    assert_eq!(c.line("second reply").await, "OK COMMAND 2 COMPLETED SECOND");
    assert_eq!(t0.elapsed().as_millis(), 3000, "released with the first, not before it");
    let t1 = Instant::now();
    c.send("THIRD").await;
    assert_eq!(c.line("third reply").await, "OK COMMAND 3 COMPLETED THIRD");
    assert_eq!(t1.elapsed().as_millis(), 500);
    port.shutdown.cancel();
}

#[tokio::test(start_paused = true)]
async fn a_full_buffer_is_reported_to_the_client() {
    let port = start_port(fake_gateway().await, delay(10.0), delay(0.0), |c| c.buffer_bytes = 100).await;
    let mut c = Client::connect(port.addr).await;
    let _ = c.line("the greeting").await;
    for i in 0..6 {
        c.send(&format!("MOVE WALKING FORWARD {i} STEPS")).await; // 27 bytes with the newline
    }
    // Three lines fit in 100 bytes; the others are refused at once, naming the line.
    for i in 3..6 {
        let l = c.line("a buffer error").await;
        assert!(l.starts_with("KO LINK BUFFER_FULL uplink"), "{l}");
        assert!(l.ends_with(&format!("MOVE WALKING FORWARD {i} STEPS")), "{l}");
    }
    for i in 0..3 {
        assert_eq!(c.line("a reply").await, format!("OK COMMAND {} COMPLETED MOVE WALKING FORWARD {i} STEPS", i + 1));
    }
    port.shutdown.cancel();
}

#[tokio::test]
async fn an_unreachable_gateway_is_reported_not_hung() {
    // A port that was free a moment ago: nothing listens there.
    let gateway = TcpListener::bind("127.0.0.1:0").await.expect("bind").local_addr().expect("addr");
    let port = start_port(gateway, delay(1.0), delay(1.0), |_| {}).await;
    let mut c = Client::connect(port.addr).await;
    let l = timeout(Duration::from_secs(10), c.line("the error line")).await.expect("answered within 10 s");
    assert!(l.starts_with("KO LINK GATEWAY_UNREACHABLE"), "{l}");
    assert!(l.contains(&gateway.to_string()), "{l}");
    let end = timeout(Duration::from_secs(10), c.lines.next_line()).await.expect("closed within 10 s");
    assert!(matches!(end, Ok(None)), "connection closed after the error");
    port.shutdown.cancel();
}

#[tokio::test]
async fn real_time_round_trip_with_a_short_delay() {
    let port = start_port(fake_gateway().await, delay(0.3), delay(0.3), |_| {}).await;
    let mut c = Client::connect(port.addr).await;
    let _ = c.line("the greeting").await;
    for i in 0..3 {
        let sent = std::time::Instant::now();
        c.send(&format!("QUERY PARAM p{i}")).await;
        assert_eq!(c.line("the reply").await, format!("OK COMMAND {} COMPLETED QUERY PARAM p{i}", i + 1));
        let rtt = sent.elapsed();
        assert!(rtt >= Duration::from_millis(600), "reply after {rtt:?}, before 2 x delay");
        assert!(rtt < Duration::from_millis(750), "reply after {rtt:?}");
    }
    port.shutdown.cancel();
}

#[tokio::test(start_paused = true)]
async fn the_gateway_closing_reaches_the_client_after_the_delay() {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let gateway = listener.local_addr().expect("addr");
    tokio::spawn(async move {
        if let Ok((mut s, _)) = listener.accept().await {
            let _ = s.write_all(b"OK RCP bye\n").await;
        }
    });
    let port = start_port(gateway, delay(1.0), delay(1.5), |_| {}).await;
    let t0 = Instant::now();
    let mut c = Client::connect(port.addr).await;
    assert_eq!(c.line("the greeting").await, "OK RCP bye");
    let end = timeout(PATIENCE, c.lines.next_line()).await.expect("closed in time");
    assert!(matches!(end, Ok(None)));
    assert_eq!(t0.elapsed().as_millis(), 1500);
    port.shutdown.cancel();
}

#[tokio::test]
async fn run_serves_the_port_in_process_and_stops_on_shutdown() {
    let gateway = fake_gateway().await;
    // A port that was free a moment ago.
    let listen = TcpListener::bind("127.0.0.1:0").await.expect("bind").local_addr().expect("addr");
    let mut config = delay_relay::Config { dds_enabled: false, ..delay_relay::Config::default() };
    config.rcp.listen = listen;
    config.rcp.gateway = gateway;
    config.uplink.delay_s = 0.1;
    config.downlink.delay_s = 0.1;
    let shutdown = CancellationToken::new();
    let relay = tokio::spawn(delay_relay::run(config, shutdown.clone()));
    let sock = timeout(Duration::from_secs(10), async {
        loop {
            match TcpStream::connect(listen).await {
                Ok(s) => break s,
                Err(_) => tokio::time::sleep(Duration::from_millis(20)).await,
            }
        }
    })
    .await
    .expect("the delayed port accepts within 10 s");
    let (r, w) = sock.into_split();
    let mut c = Client { lines: BufReader::new(r).lines(), w };
    assert!(c.line("the greeting").await.starts_with("OK RCP"));
    c.send("QUERY POSITION").await;
    assert_eq!(c.line("the reply").await, "OK COMMAND 1 COMPLETED QUERY POSITION");
    shutdown.cancel();
    let result = timeout(Duration::from_secs(10), relay).await.expect("run returns after shutdown");
    assert!(matches!(result, Ok(Ok(()))), "{result:?}");
}

/// The rcp_tls crate's openssl-made test certificates.
fn tls_fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../rcp_tls/tests/fixtures").join(name)
}

/// A TLS gateway stand-in: the fake gateway's dialogue inside TLS (server certificate only).
async fn fake_tls_gateway() -> SocketAddr {
    let files = rcp_tls::ServerFiles { cert: tls_fixture("gateway.pem"), key: tls_fixture("gateway.key"), client_ca: None, crl: None };
    let acceptor = rcp_tls::TlsAcceptor::from(files.config().expect("server config"));
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind gateway");
    let addr = listener.local_addr().expect("gateway addr");
    tokio::spawn(async move {
        while let Ok((sock, _)) = listener.accept().await {
            let _ = sock.set_nodelay(true);
            let acceptor = acceptor.clone();
            tokio::spawn(async move {
                let Ok(tls) = acceptor.accept(sock).await else { return };
                let (r, mut w) = tokio::io::split(tls);
                let mut lines = BufReader::new(r).lines();
                let _ = w.write_all(b"OK RCP fake gateway\n").await;
                let _ = w.flush().await;
                let mut n = 0;
                while let Ok(Some(line)) = lines.next_line().await {
                    n += 1;
                    let _ = w.write_all(format!("OK COMMAND {n} COMPLETED {line}\n").as_bytes()).await;
                    let _ = w.flush().await;
                }
            });
        }
    });
    addr
}

async fn tls_connect(addr: SocketAddr) -> tokio_rustls::client::TlsStream<TcpStream> {
    let files = rcp_tls::ClientFiles { ca: tls_fixture("ca.pem"), cert: None, key: None };
    let connector = rcp_tls::TlsConnector::from(files.config().expect("client config"));
    let sock = TcpStream::connect(addr).await.expect("connect to the TLS port");
    sock.set_nodelay(true).expect("nodelay");
    connector.connect(rcp_tls::server_name("127.0.0.1").expect("name"), sock).await.expect("handshake through the link")
}

#[tokio::test(start_paused = true)]
async fn a_tls_connection_crosses_the_link_unread_and_delayed() {
    let port = start_port_framed(fake_tls_gateway().await, delay(2.0), delay(2.0), Framing::Bytes, |_| {}).await;
    let t0 = Instant::now();
    let tls = tls_connect(port.addr).await;
    // TLS 1.3: ClientHello up, ServerHello..Finished down: one round trip at least.
    assert!(t0.elapsed() >= Duration::from_secs(4), "handshake in {:?}", t0.elapsed());
    let (r, mut w) = tokio::io::split(tls);
    let mut lines = BufReader::new(r).lines();
    let greeting = timeout(PATIENCE, lines.next_line()).await.expect("greeting in time").expect("read").expect("a line");
    assert_eq!(greeting, "OK RCP fake gateway");
    let sent = Instant::now();
    w.write_all(b"QUERY POSITION\n").await.expect("send");
    w.flush().await.expect("flush");
    let reply = timeout(PATIENCE, lines.next_line()).await.expect("reply in time").expect("read").expect("a line");
    assert_eq!(reply, "OK COMMAND 1 COMPLETED QUERY POSITION");
    let rtt = sent.elapsed();
    assert!(rtt >= Duration::from_secs(4) && rtt < Duration::from_millis(4010), "reply after {rtt:?}");
    port.shutdown.cancel();
}

#[tokio::test(start_paused = true)]
async fn a_tls_connection_the_link_cannot_carry_is_closed_not_written_into() {
    // A gateway that is down: the relay says nothing inside the client's would-be TLS stream.
    let gone = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let addr = gone.local_addr().expect("addr");
    drop(gone);
    let port = start_port_framed(addr, delay(0.5), delay(0.5), Framing::Bytes, |_| {}).await;
    let mut sock = TcpStream::connect(port.addr).await.expect("connect");
    let mut got = Vec::new();
    let n = timeout(PATIENCE, tokio::io::AsyncReadExt::read_to_end(&mut sock, &mut got)).await.expect("closed in time");
    assert!(n.is_ok() && got.is_empty(), "{:?}", String::from_utf8_lossy(&got));
    // A link whose buffer cannot hold one chunk: the connection is closed, no KO LINK line is written.
    let port = start_port_framed(fake_tls_gateway().await, delay(0.5), delay(0.5), Framing::Bytes, |c| c.buffer_bytes = 64).await;
    let mut sock = TcpStream::connect(port.addr).await.expect("connect");
    sock.write_all(&[0x16; 512]).await.expect("send");
    let mut got = Vec::new();
    let _ = timeout(PATIENCE, tokio::io::AsyncReadExt::read_to_end(&mut sock, &mut got)).await.expect("closed in time");
    assert!(!String::from_utf8_lossy(&got).contains("KO LINK"), "{:?}", String::from_utf8_lossy(&got));
}

#[tokio::test(start_paused = true)]
async fn a_connection_silent_both_ways_for_the_idle_timeout_is_closed() {
    let port = start_port(fake_gateway().await, delay(1.0), delay(1.0), |c| c.idle_timeout_s = 60.0).await;
    let mut c = Client::connect(port.addr).await;
    c.line("the greeting").await;
    let last = Instant::now();
    c.send("QUERY POSITION").await;
    c.line("the reply").await;
    // The reply was the last byte read (2 s after the query): closed 60 s after it.
    let end = timeout(PATIENCE, c.lines.next_line()).await.expect("closed in time").expect("clean end");
    assert_eq!(end, None);
    let quiet = last.elapsed();
    assert!(quiet >= Duration::from_secs(61) && quiet < Duration::from_secs(64), "closed after {quiet:?}");
    port.shutdown.cancel();
}

#[tokio::test(start_paused = true)]
async fn a_client_that_stops_reading_is_dropped_after_the_write_timeout() {
    // A gateway that writes without end, and tells when its peer is gone.
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let gateway = listener.local_addr().expect("addr");
    let (gone_tx, gone) = tokio::sync::oneshot::channel();
    tokio::spawn(async move {
        let (sock, _) = listener.accept().await.expect("accept");
        let _ = sock.set_nodelay(true);
        let (mut r, mut w) = sock.into_split();
        let line = [b'x'; 1023];
        loop {
            let wrote = tokio::select! {
                w = async { w.write_all(&line).await?; w.write_all(b"\n").await } => w,
                _ = tokio::io::AsyncReadExt::read_u8(&mut r) => Err(std::io::ErrorKind::UnexpectedEof.into()),
            };
            if wrote.is_err() {
                let _ = gone_tx.send(());
                return;
            }
        }
    });
    let port = start_port(gateway, delay(0.1), delay(0.1), |c| {
        c.write_timeout_s = 5.0;
        c.buffer_bytes = 64 << 20;
    })
    .await;
    let silent = TcpStream::connect(port.addr).await.expect("connect");
    timeout(PATIENCE, gone).await.expect("the relay dropped the connection").expect("signal");
    drop(silent);
    // The port still serves.
    let mut c = Client::connect(port.addr).await;
    c.send("QUERY POSITION").await;
    port.shutdown.cancel();
}
