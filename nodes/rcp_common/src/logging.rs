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

/// The default filter: our crates at info, the DDS stack only when it errs (it is chatty at info).
pub const DEFAULT_FILTER: &str = "info,rustdds=error,ros2_client=error";

/// The DDS stack's crates, kept at `error` unless `RUST_LOG` names them: `RUST_LOG=debug` is about our nodes,
/// and would otherwise bury them under every discovery packet and echo each `/rosout` line twice.
const DDS_TARGETS: [&str; 2] = ["rustdds", "ros2_client"];

/// The filter for `RUST_LOG` (empty or unset: [`DEFAULT_FILTER`]), with the DDS stack kept quiet unless named.
pub fn filter_for(rust_log: Option<&str>) -> EnvFilter {
    let spec = rust_log.map(str::trim).filter(|s| !s.is_empty()).unwrap_or(DEFAULT_FILTER);
    let mut filter = EnvFilter::builder().parse_lossy(spec);
    for target in DDS_TARGETS {
        if !spec.contains(target) {
            if let Ok(directive) = format!("{target}=error").parse() {
                filter = filter.add_directive(directive);
            }
        }
    }
    filter
}

/// Installs stderr output (filter from `RUST_LOG` through [`filter_for`]) and the `/rosout` forwarder.
/// Calling it twice is harmless (the second call does nothing).
pub fn init() {
    let filter = filter_for(std::env::var("RUST_LOG").ok().as_deref());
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;

    /// Counts the events that pass the filter, by whether they came from the DDS stack.
    struct Count(Arc<[AtomicUsize; 2]>);

    impl<S: Subscriber> Layer<S> for Count {
        fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
            let dds = usize::from(event.metadata().target().starts_with("rustdds"));
            self.0[dds].fetch_add(1, Ordering::SeqCst);
        }
    }

    fn passed(rust_log: Option<&str>) -> [usize; 2] {
        let counts = Arc::new([AtomicUsize::new(0), AtomicUsize::new(0)]);
        let subscriber = tracing_subscriber::registry().with(filter_for(rust_log)).with(Count(counts.clone()));
        tracing::subscriber::with_default(subscriber, || {
            tracing::debug!(target: "rcp_gateway::core", "ours");
            tracing::info!(target: "rustdds::discovery", "theirs");
        });
        [counts[0].load(Ordering::SeqCst), counts[1].load(Ordering::SeqCst)]
    }

    #[test]
    fn a_global_level_raises_our_crates_but_not_the_dds_stack() {
        assert_eq!(passed(Some("debug")), [1, 0]);
        assert_eq!(passed(Some("info")), [0, 0]);
        assert_eq!(passed(None), [0, 0]);
        assert_eq!(passed(Some("  ")), [0, 0]);
    }

    #[test]
    fn naming_the_dds_stack_lets_it_through() {
        assert_eq!(passed(Some("debug,rustdds=info")), [1, 1]);
    }
}
