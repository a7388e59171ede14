//! Tracing for every node: human-readable lines on stderr, and the same events on `/rosout` once the node
//! exists, so `ros2 topic echo /rosout` and rqt_console see them.

use std::sync::Mutex;

use ros2_client::{NodeLoggingHandle, RosoutRaw};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

static ROSOUT: Mutex<Option<NodeLoggingHandle>> = Mutex::new(None);

/// The default filter: our crates at info, the DDS stack only when it warns (it is chatty at info).
pub const DEFAULT_FILTER: &str = "info,rustdds=error,ros2_client=error";

/// Installs stderr output (filter from `RUST_LOG`, else [`DEFAULT_FILTER`]) and the `/rosout` forwarder.
/// Calling it twice is harmless (the second call does nothing).
pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    use std::io::IsTerminal;
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal());
    let _ = tracing_subscriber::registry().with(filter).with(fmt).with(RosoutLayer).try_init();
}

pub(crate) fn attach_rosout(handle: NodeLoggingHandle) {
    *ROSOUT.lock().unwrap_or_else(|p| p.into_inner()) = Some(handle);
}

pub(crate) fn detach_rosout() {
    *ROSOUT.lock().unwrap_or_else(|p| p.into_inner()) = None;
}

/// Forwards events of level INFO and above to `/rosout`, except the DDS stack's own (which would loop:
/// ros2-client logs every rosout line it publishes).
#[derive(Debug)]
struct RosoutLayer;

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let level = *meta.level();
        if level > Level::INFO || meta.target().starts_with("ros2_client") || meta.target().starts_with("rustdds") {
            return;
        }
        let mut text = MessageText::default();
        event.record(&mut text);
        // Events bridged from the `log` crate (the DDS stack logs that way) carry their real origin in a field.
        if text.log_target.starts_with("ros2_client") || text.log_target.starts_with("rustdds") {
            return;
        }
        let Ok(guard) = ROSOUT.try_lock() else { return };
        let Some(handle) = guard.as_ref() else { return };
        let ros_level = match level {
            Level::ERROR => ros2_client::ros2::LogLevel::Error,
            Level::WARN => ros2_client::ros2::LogLevel::Warn,
            _ => ros2_client::ros2::LogLevel::Info,
        };
        let name = handle.base_name().to_owned();
        handle.rosout_raw(
            ros2_client::builtin_interfaces::Time::now(),
            ros_level,
            &name,
            &text.text,
            meta.file().unwrap_or(""),
            meta.module_path().unwrap_or(""),
            meta.line().unwrap_or(0),
        );
    }
}

/// Renders an event as `message key=value ...`, keeping apart the origin of `log`-crate events.
#[derive(Default)]
struct MessageText {
    text: String,
    log_target: String,
}

impl Visit for MessageText {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write;
        match field.name() {
            "message" => {
                let _ = write!(self.text, "{value:?}");
            }
            name if name.starts_with("log.") => {}
            name => {
                let _ = write!(self.text, " {name}={value:?}");
            }
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        match field.name() {
            "message" => self.text.push_str(value),
            "log.target" => self.log_target = value.to_owned(),
            name if name.starts_with("log.") => {}
            name => self.text.push_str(&format!(" {name}={value}")),
        }
    }
}
