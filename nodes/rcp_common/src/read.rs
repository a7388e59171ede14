//! The loop every node runs for each topic it reads: take samples until shutdown (or until the subscription
//! ends), hand each to a callback, and log the ones that cannot be decoded instead of ending.

use futures::StreamExt;
use ros2_client::Subscription;
use serde::de::DeserializeOwned;

use crate::Shutdown;

/// Feeds every sample of `sub` to `on_message` until `shutdown` triggers or the subscription ends. A sample that
/// cannot be decoded is logged (with `topic`) and skipped.
pub async fn until_shutdown<T: DeserializeOwned + 'static>(
    sub: Subscription<T>,
    topic: &str,
    shutdown: Shutdown,
    mut on_message: impl FnMut(T),
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    loop {
        tokio::select! {
            () = shutdown.wait() => break,
            item = stream.next() => match item {
                Some(Ok((msg, _))) => on_message(msg),
                Some(Err(e)) => tracing::warn!(topic, error = %e, "bad sample skipped"),
                None => break,
            },
        }
    }
}
