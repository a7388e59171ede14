//! The loop every node runs for each topic it reads: take samples until shutdown (or until the subscription
//! ends), hand each to a callback, and log the ones that cannot be decoded instead of ending.

use futures::StreamExt;
use ros2_client::{MessageInfo, Subscription};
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
    with_info(sub, topic, shutdown, move |msg, _| on_message(msg)).await
}

/// [`until_shutdown`], the callback also given each sample's info (its writer, its time stamps).
pub async fn with_info<T: DeserializeOwned + 'static>(
    sub: Subscription<T>,
    topic: &str,
    shutdown: Shutdown,
    mut on_message: impl FnMut(T, MessageInfo),
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    loop {
        tokio::select! {
            () = shutdown.wait() => break,
            item = stream.next() => match item {
                Some(Ok((msg, info))) => on_message(msg, info),
                Some(Err(e)) => tracing::warn!(topic, error = %e, "bad sample skipped"),
                None => break,
            },
        }
    }
}
