//! Round-trip benchmark: QUERY POSITION latency (p50, p99) and aggregate lines/s with 1, 100 and 1000 concurrent
//! clients, beside a plain tokio line-echo server measured in the same run (the floor); the same over the TLS port
//! beside plaintext, and TLS handshakes per second (rustls, P-256 certificates made by openssl, from
//! `nodes/rcp_tls/tests/fixtures`); and the gateway's memory per idle session (measured in a child process, so
//! client-side memory is not counted).
//!
//! `cargo bench -p rcp_gateway --bench rtt` (options: `-- --seconds 2`).

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rcp_gateway::{
    motion_channel, Gateway, GatewayConfig, MotionGoal, MotionHandle, NoTranscript, ParamTarget, ParamValue,
    PoseEstimate, RobotError, RobotEvent, RobotPort, RobotView,
};
use rcp_protocol::ObjectId;
use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncWrite, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::broadcast;

/// A robot with a fixed pose; the benchmark only queries.
struct BenchRobot {
    events: broadcast::Sender<RobotEvent>,
}

impl RobotView for BenchRobot {
    fn pose_estimate(&self) -> Option<PoseEstimate> {
        Some(PoseEstimate { x_m: 12.345, y_m: -0.5, confidence: 0.75 })
    }
    fn sensor_labels(&self) -> Vec<String> {
        Vec::new()
    }
    fn sensor_value(&self, _label: &str) -> Option<String> {
        None
    }
}

impl RobotPort for BenchRobot {
    async fn start_motion(&self, _goal: MotionGoal) -> Result<MotionHandle, RobotError> {
        let (handle, driver) = motion_channel(1);
        driver.finish(Ok(None));
        Ok(handle)
    }
    async fn grab_strategies(&self, _object: ObjectId) -> Result<Vec<rcp_gateway::Strategy>, RobotError> {
        Ok(Vec::new())
    }
    async fn drop_strategies(
        &self,
        _object: ObjectId,
        _target: rcp_protocol::DropTarget,
    ) -> Result<rcp_gateway::DropOffer, RobotError> {
        Ok(rcp_gateway::DropOffer::Here { strategies: Vec::new(), place: [0.0; 3] })
    }
    async fn get_param(&self, target: ParamTarget) -> Result<ParamValue, RobotError> {
        Err(RobotError::Unavailable { service: target.node, timeout_s: 0.0 })
    }
    async fn set_param(&self, _target: ParamTarget, _value: ParamValue) -> Result<(), RobotError> {
        Ok(())
    }
    async fn set_pose(&self, _fix: PoseEstimate) -> Result<(), RobotError> {
        Ok(())
    }
    async fn stop_all(&self) -> Result<(), RobotError> {
        Ok(())
    }
    fn events(&self) -> broadcast::Receiver<RobotEvent> {
        self.events.subscribe()
    }
}

fn bench_config() -> GatewayConfig {
    // 1000 observers need 4000 slots: at most a quarter of them may be sessions of profiles without a secret.
    // The per-session line rate (200 lines/s by default) is lifted: the bench measures the gateway, not its limit.
    GatewayConfig {
        listen: SocketAddr::from(([127, 0, 0, 1], 0)),
        max_sessions: 4400,
        line_rate_hz: 1e9,
        line_burst: 1_000_000,
        ..GatewayConfig::default()
    }
}

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../rcp_tls/tests/fixtures").join(name)
}

async fn start_gateway() -> (SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let (addr, _, stop) = start_gateway_with(bench_config()).await;
    (addr, stop)
}

/// A gateway serving its plain port and a TLS port (server certificate only, as most operators would use it).
async fn start_tls_gateway() -> (SocketAddr, SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let mut config = bench_config();
    config.tls.listen = SocketAddr::from(([127, 0, 0, 1], 0));
    config.tls.cert = Some(fixture("gateway.pem"));
    config.tls.key = Some(fixture("gateway.key"));
    let (addr, tls, stop) = start_gateway_with(config).await;
    (addr, tls.expect("TLS port"), stop)
}

async fn start_gateway_with(config: GatewayConfig) -> (SocketAddr, Option<SocketAddr>, tokio::sync::oneshot::Sender<()>) {
    let robot = Arc::new(BenchRobot { events: broadcast::channel(4).0 });
    let gateway = Gateway::bind(config, robot, Arc::new(NoTranscript)).await.expect("bind gateway");
    let addr = gateway.local_addr();
    let tls = gateway.local_tls_addr();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(gateway.run(async move {
        let _ = stopped.await;
    }));
    (addr, tls, stop)
}

/// The floor: the least a tokio line server can do per line.
async fn start_echo() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind echo");
    let addr = listener.local_addr().expect("echo addr");
    tokio::spawn(async move {
        while let Ok((stream, _)) = listener.accept().await {
            let _ = stream.set_nodelay(true);
            tokio::spawn(async move {
                let (r, mut w) = stream.into_split();
                let mut r = BufReader::new(r);
                let mut line = String::new();
                while matches!(r.read_line(&mut line).await, Ok(n) if n > 0) {
                    if w.write_all(line.as_bytes()).await.is_err() {
                        break;
                    }
                    line.clear();
                }
            });
        }
    });
    addr
}

/// How a benchmark client reaches its server.
#[derive(Clone)]
enum Transport {
    Plain,
    Tls(rcp_tls::TlsConnector),
}

fn tls_transport() -> Transport {
    let files = rcp_tls::ClientFiles { ca: fixture("ca.pem"), cert: None, key: None };
    Transport::Tls(rcp_tls::TlsConnector::from(files.config().expect("client config")))
}

struct Conn {
    reader: Box<dyn AsyncBufRead + Send + Unpin>,
    writer: Box<dyn AsyncWrite + Send + Unpin>,
    line: String,
}

impl Conn {
    async fn open(addr: SocketAddr, gateway: bool) -> Conn {
        Self::open_over(addr, gateway, &Transport::Plain).await
    }

    async fn open_over(addr: SocketAddr, gateway: bool, transport: &Transport) -> Conn {
        let stream = TcpStream::connect(addr).await.expect("connect");
        let _ = stream.set_nodelay(true);
        let (reader, writer): (Box<dyn AsyncBufRead + Send + Unpin>, Box<dyn AsyncWrite + Send + Unpin>) = match transport {
            Transport::Plain => {
                let (r, w) = stream.into_split();
                (Box::new(BufReader::new(r)), Box::new(w))
            }
            Transport::Tls(connector) => {
                let name = rcp_tls::server_name("127.0.0.1").expect("name");
                let tls = connector.connect(name, stream).await.expect("TLS handshake");
                let (r, w) = tokio::io::split(tls);
                (Box::new(BufReader::new(r)), Box::new(w))
            }
        };
        let mut conn = Conn { reader, writer, line: String::new() };
        if gateway {
            conn.read().await; // greeting
            conn.round_trip(b"CONNECT observer\n").await;
        }
        conn
    }

    async fn read(&mut self) {
        self.line.clear();
        let n = self.reader.read_line(&mut self.line).await.expect("read");
        assert!(n > 0, "server closed the connection");
    }

    async fn round_trip(&mut self, request: &[u8]) {
        self.writer.write_all(request).await.expect("write");
        self.writer.flush().await.expect("flush");
        self.read().await;
    }
}

struct Figures {
    p50_us: f64,
    p99_us: f64,
    lines_per_s: f64,
}

/// Closed loop (`pace: None`): every client sends its next line as soon as the reply arrives, which measures
/// saturation throughput. Paced: every client sends one line per `pace`, phases spread, which measures latency at a
/// given aggregate load.
async fn measure(addr: SocketAddr, gateway: bool, clients: usize, seconds: f64, pace: Option<Duration>) -> Figures {
    measure_over(addr, gateway, &Transport::Plain, clients, seconds, pace).await
}

async fn measure_over(
    addr: SocketAddr,
    gateway: bool,
    transport: &Transport,
    clients: usize,
    seconds: f64,
    pace: Option<Duration>,
) -> Figures {
    let mut conns = Vec::with_capacity(clients);
    for _ in 0..clients {
        conns.push(Conn::open_over(addr, gateway, transport).await);
    }
    let request: &'static [u8] = b"QUERY POSITION\n";
    let warmup = Duration::from_millis(300);
    let measure = Duration::from_secs_f64(seconds);
    let start = Instant::now() + Duration::from_millis(50);
    let mut tasks = Vec::with_capacity(clients);
    for (index, mut conn) in conns.into_iter().enumerate() {
        tasks.push(tokio::spawn(async move {
            let phase = pace.map_or(Duration::ZERO, |p| p.mul_f64(index as f64 / clients as f64));
            tokio::time::sleep_until((start + phase).into()).await;
            let mut next = start + phase;
            let begin = start + warmup;
            let end = begin + measure;
            let mut latencies = Vec::new();
            loop {
                let sent = Instant::now();
                if sent >= end {
                    break;
                }
                conn.round_trip(request).await;
                if sent >= begin {
                    latencies.push(sent.elapsed());
                }
                if let Some(pace) = pace {
                    next += pace;
                    tokio::time::sleep_until(next.into()).await;
                }
            }
            if gateway {
                assert!(conn.line.contains("COMPLETED POSITION"), "unexpected reply {:?}", conn.line);
            }
            latencies
        }));
    }
    let mut all = Vec::new();
    for task in tasks {
        all.extend(task.await.expect("client task"));
    }
    all.sort();
    let pick = |q: f64| all[((all.len() as f64 - 1.0) * q).round() as usize].as_secs_f64() * 1e6;
    Figures { p50_us: pick(0.5), p99_us: pick(0.99), lines_per_s: all.len() as f64 / measure.as_secs_f64() }
}

/// Connections opened and greeted per second, `parallel` at a time, over `transport` (for TLS: the handshake).
async fn connects_per_s(addr: SocketAddr, transport: &Transport, total: usize, parallel: usize) -> f64 {
    let start = Instant::now();
    let mut tasks = Vec::new();
    for worker in 0..parallel {
        let transport = transport.clone();
        let count = total / parallel + usize::from(worker < total % parallel);
        tasks.push(tokio::spawn(async move {
            for _ in 0..count {
                let mut conn = Conn::open_over(addr, false, &transport).await;
                conn.read().await; // the greeting: the session is up
            }
        }));
    }
    for task in tasks {
        task.await.expect("connect task");
    }
    total as f64 / start.elapsed().as_secs_f64()
}

fn vm_rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Child mode: serve a gateway, print its port, run until stdin closes.
fn child() {
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    let (addr, _stop) = runtime.block_on(start_gateway());
    println!("{}", addr.port());
    // The runtime's workers serve while this thread waits for the parent to close stdin.
    let mut line = String::new();
    let _ = std::io::stdin().read_line(&mut line);
}

async fn memory_per_idle_session(sessions: usize) -> f64 {
    let exe = std::env::current_exe().expect("own path");
    let mut child = tokio::process::Command::new(exe)
        .env("RCP_BENCH_CHILD", "1")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("spawn child gateway");
    let pid = child.id().expect("child pid");
    let mut out = BufReader::new(child.stdout.take().expect("child stdout"));
    let mut port = String::new();
    out.read_line(&mut port).await.expect("child port");
    let addr = SocketAddr::from(([127, 0, 0, 1], port.trim().parse().expect("port number")));
    // Warm the allocator and the runtime with a few sessions first, so their one-off cost is not counted.
    let mut warm = Vec::new();
    for _ in 0..20 {
        warm.push(Conn::open(addr, true).await);
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    let before = vm_rss_kib(pid);
    let mut conns = Vec::with_capacity(sessions);
    for _ in 0..sessions {
        conns.push(Conn::open(addr, true).await);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let after = vm_rss_kib(pid);
    drop(conns);
    drop(child.stdin.take());
    let _ = child.wait().await;
    (after.saturating_sub(before)) as f64 * 1024.0 / sessions as f64
}

fn main() {
    // RUST_LOG=debug shows what the gateway under test does (nothing by default: logging would be measured).
    if std::env::var_os("RUST_LOG").is_some() {
        tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).init();
    }
    if std::env::var_os("RCP_BENCH_CHILD").is_some() {
        child();
        return;
    }
    let args: Vec<String> = std::env::args().collect();
    let seconds = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    runtime.block_on(async {
        let (gateway, _stop) = start_gateway().await;
        let echo = start_echo().await;
        println!("QUERY POSITION round trip, {seconds} s per run, gateway and echo floor in one process (2 workers)");
        println!("{:>8} | {:>10} {:>10} {:>12} | {:>10} {:>10} {:>12} | {:>9} {:>9}", "clients", "gw p50 us", "gw p99 us", "gw lines/s", "echo p50", "echo p99", "echo lines/s", "p99 ratio", "rate ratio");
        let rate: f64 = 10_000.0;
        for (label, paced) in [("closed loop (saturation)", false), ("paced, 10000 lines/s in aggregate", true)] {
        println!("-- {label}");
        for clients in [1usize, 100, 1000] {
            let pace = paced.then(|| Duration::from_secs_f64(clients as f64 / rate));
            let gw = measure(gateway, true, clients, seconds, pace).await;
            let floor = measure(echo, false, clients, seconds, pace).await;
            println!(
                "{clients:>8} | {:>10.0} {:>10.0} {:>12.0} | {:>10.0} {:>10.0} {:>12.0} | {:>9.2} {:>9.2}",
                gw.p50_us, gw.p99_us, gw.lines_per_s, floor.p50_us, floor.p99_us, floor.lines_per_s,
                gw.p99_us / floor.p99_us, floor.lines_per_s / gw.lines_per_s,
            );
        }
        }
        let (plain_port, tls_port, _stop_tls) = start_tls_gateway().await;
        let tls = tls_transport();
        println!("-- TLS 1.3 (rustls, ECDSA P-256) beside plaintext, one gateway serving both ports, closed loop");
        println!("{:>8} | {:>10} {:>10} {:>12} | {:>10} {:>10} {:>12} | {:>9} {:>9}", "clients", "tls p50", "tls p99", "tls lines/s", "plain p50", "plain p99", "plain lines/s", "p99 ratio", "rate ratio");
        for clients in [1usize, 100, 1000] {
            let secure = measure_over(tls_port, true, &tls, clients, seconds, None).await;
            let plain = measure_over(plain_port, true, &Transport::Plain, clients, seconds, None).await;
            println!(
                "{clients:>8} | {:>10.0} {:>10.0} {:>12.0} | {:>10.0} {:>10.0} {:>12.0} | {:>9.2} {:>9.2}",
                secure.p50_us, secure.p99_us, secure.lines_per_s, plain.p50_us, plain.p99_us, plain.lines_per_s,
                secure.p99_us / plain.p99_us, plain.lines_per_s / secure.lines_per_s,
            );
        }
        let handshakes = connects_per_s(tls_port, &tls, 1000, 8).await;
        let connects = connects_per_s(plain_port, &Transport::Plain, 1000, 8).await;
        println!("sessions opened per second, 8 at a time: TLS {handshakes:.0}/s, plaintext {connects:.0}/s (ratio {:.2})", connects / handshakes);
        let per_session = memory_per_idle_session(1000).await;
        println!("memory per idle connected session (gateway process RSS growth / 1000): {:.1} KiB", per_session / 1024.0);
    });
}
