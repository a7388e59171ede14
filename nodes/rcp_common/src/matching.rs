//! Waiting for a remote peer to match: a service server, an action server, a subscription.
//!
//! ros2-client's own waits (`Client::wait_for_service`, `Publisher::wait_for_subscription`) look at the node's
//! match tables once, then re-look only when the spinner hands them a graph event. The spinner hands events over
//! with `try_send` into an 8-slot channel per waiter and drops what does not fit, so a burst of discovery (a node
//! with a few dozen endpoints matching at once, plus the `ros_discovery_info` repeats) can drop the one event
//! that would have ended the wait. The table is right by then; nobody looks at it again, and the wait lasts
//! until the caller's timeout although the peer is there. It was seen about once in 20 client starts against the
//! arm planner.
//!
//! These waits run ros2-client's wait again every [`RECHECK`], so each round starts by reading the table afresh:
//! a lost event costs at most that long.

use std::future::Future;
use std::time::Duration;

use ros2_client::{ActionClient, Client, Message, Node, Publisher};

/// How often a wait looks at the match tables again when no graph event has ended it.
pub const RECHECK: Duration = Duration::from_millis(250);

/// Runs `make()` to completion, starting it again every [`RECHECK`]; `make` builds a fresh ros2-client wait
/// each time, and every fresh wait begins with a look at the node's match tables.
pub async fn rechecked<F, Fut>(mut make: F)
where
    F: FnMut() -> Fut,
    Fut: Future<Output = ()>,
{
    while tokio::time::timeout(RECHECK, make()).await.is_err() {
        tracing::debug!("no graph event ended the wait within {RECHECK:?}: looking at the match tables again");
    }
}

/// Waits until `client`'s request writer and response reader have both matched a server. Never returns when
/// there is none: bound it with a timeout.
pub async fn wait_for_service<Req: Message + 'static, Resp: Message + 'static>(client: &Client<Req, Resp>, node: &Node) {
    rechecked(|| client.wait_for_service(node)).await;
}

/// Whether `client` has matched a server right now (one look at the match tables, no wait).
pub fn is_matched<Req: Message + 'static, Resp: Message + 'static>(client: &Client<Req, Resp>, node: &Node) -> bool {
    futures::FutureExt::now_or_never(client.wait_for_service(node)).is_some()
}

/// Waits until the goal, result and cancel services of an action server have all matched `client`.
pub async fn wait_for_action_server<G, R, F>(client: &ActionClient<G, R, F>, node: &Node)
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
{
    wait_for_service(client.goal_client(), node).await;
    wait_for_service(client.result_client(), node).await;
    wait_for_service(client.cancel_client(), node).await;
}

/// Waits until `publisher` has matched at least one subscription.
pub async fn wait_for_subscription<M: Message>(publisher: &Publisher<M>, node: &Node) {
    rechecked(|| publisher.wait_for_subscription(node)).await;
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::*;

    #[tokio::test(start_paused = true)]
    async fn a_wait_whose_wake_up_was_lost_ends_at_the_next_recheck() {
        // The first two waits never wake (their event was dropped); the third finds the table already matched.
        let rounds = AtomicUsize::new(0);
        let started = tokio::time::Instant::now();
        rechecked(|| {
            let n = rounds.fetch_add(1, Ordering::SeqCst);
            async move {
                if n < 2 {
                    std::future::pending::<()>().await;
                }
            }
        })
        .await;
        assert_eq!(rounds.load(Ordering::SeqCst), 3);
        assert_eq!(started.elapsed(), 2 * RECHECK);
    }

    #[tokio::test(start_paused = true)]
    async fn a_wait_that_ends_by_itself_is_not_started_again() {
        let rounds = AtomicUsize::new(0);
        rechecked(|| {
            rounds.fetch_add(1, Ordering::SeqCst);
            std::future::ready(())
        })
        .await;
        assert_eq!(rounds.load(Ordering::SeqCst), 1);
    }
}
