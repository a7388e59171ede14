//! The types work with ros2-client as they are: a Walk action server and client, the grasp strategy
//! service and a JointState topic, all created through `rcp_msgs::ros` and talking over DDS in
//! one process.

use std::future::Future;
use std::time::Duration;

use rcp_msgs::rcp::{
    ListGrabStrategiesRequest, ListGrabStrategiesResponse, ListGrabStrategiesService, WalkAction, WalkFeedback,
    WalkGoal, WalkResult,
};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::{ros, sample::sample};
use ros2_client::action::{ActionClientQosPolicies, ActionServerQosPolicies, GoalEndStatus};
use ros2_client::qos::{Durability, History};
use ros2_client::{AsyncActionServer, Context, ContextOptions, Name, Node, NodeName, NodeOptions, QosProfile};

/// Discovery between ros2-client endpoints takes well under this; reaching it means a failure.
const STEP_TIMEOUT: Duration = Duration::from_secs(30);

async fn within<T>(what: &str, f: impl Future<Output = T>) -> Result<T, String> {
    tokio::time::timeout(STEP_TIMEOUT, f).await.map_err(|_| format!("timed out waiting for {what}"))
}

fn reliable() -> QosProfile {
    QosProfile::publisher_default().durability(Durability::Volatile).history(History::KeepLast { depth: 10 })
}

/// Discovery is not symmetric: a client can see the server matched before the server's response
/// writer has matched the client's reader, and a volatile writer drops what it sends before that.
/// Transient-local requests and responses reach a reader that matches late.
fn service_qos() -> QosProfile {
    reliable().durability(Durability::TransientLocal)
}

/// A node on a domain of its own (derived from the process id and `slot`, away from the default
/// domain 0), with its spinner running on a thread. Tests running in parallel take different slots:
/// two participants of one process on one domain were seen to miss each other's service traffic.
/// Runs a ros2-client wait for a match again every 250 ms: each fresh wait reads the match tables, where the
/// spinner's wake-up alone can be lost (`rcp_common::matching`, which this crate cannot depend on, explains).
async fn matched<F: Future<Output = ()>>(mut wait: impl FnMut() -> F) {
    while tokio::time::timeout(Duration::from_millis(250), wait()).await.is_err() {}
}

fn test_node(base_name: &str, slot: u16) -> Result<Node, String> {
    let domain = 201 + 2 * (std::process::id() % 15) as u16 + slot;
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| format!("{e:?}"))?;
    let mut node = context
        .new_node(NodeName::new("/", base_name).map_err(|e| format!("{e:?}"))?, NodeOptions::new())
        .map_err(|e| format!("{e:?}"))?;
    let spinner = node.spinner().map_err(|e| format!("{e:?}"))?;
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    Ok(node)
}

fn name(base: &str) -> Result<Name, String> {
    Name::new("/", &format!("{base}_{}", std::process::id())).map_err(|e| format!("{e:?}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn walk_action_round_trip() -> Result<(), String> {
    let mut node = test_node("rcp_msgs_action_test", 0)?;
    let action = name("walk")?;
    let server_qos = ActionServerQosPolicies {
        goal_service: service_qos(),
        result_service: service_qos(),
        cancel_service: service_qos(),
        feedback_publisher: reliable(),
        status_publisher: reliable().durability(Durability::TransientLocal),
    };
    let client_qos = ActionClientQosPolicies {
        goal_service: service_qos(),
        result_service: service_qos(),
        cancel_service: service_qos(),
        feedback_subscription: reliable(),
        status_subscription: reliable().durability(Durability::TransientLocal),
    };
    let server = AsyncActionServer::new(
        ros::create_action_server::<WalkAction>(&mut node, &action, server_qos).map_err(|e| format!("{e:?}"))?,
    );
    let client = ros::create_action_client::<WalkAction>(&mut node, &action, client_qos).map_err(|e| format!("{e:?}"))?;
    let result: WalkResult = sample(4).map_err(|e| e.to_string())?;

    let serve = async {
        let handle = server.receive_new_goal().await.map_err(|e| format!("{e:?}"))?;
        let goal = server.get_new_goal(handle);
        let accepted = server.accept_goal(handle).await.map_err(|e| format!("{e:?}"))?;
        let executing = server.start_executing_goal(accepted).await.map_err(|e| format!("{e:?}"))?;
        server
            .publish_feedback(executing, WalkFeedback { steps_done: 1, steps_total: 3 })
            .await
            .map_err(|e| format!("{e:?}"))?;
        server
            .send_result_response(executing, GoalEndStatus::Succeeded, result.clone())
            .await
            .map_err(|e| format!("{e:?}"))?;
        Ok::<_, String>(goal)
    };
    let call = async {
        matched(|| client.goal_client().wait_for_service(&node)).await;
        matched(|| client.result_client().wait_for_service(&node)).await;
        let (goal_id, response) =
            client.async_send_goal(WalkGoal { steps: -3 }).await.map_err(|e| format!("{e:?}"))?;
        let (_status, got) = client.async_request_result(goal_id).await.map_err(|e| format!("{e:?}"))?;
        Ok::<_, String>((response.accepted, got))
    };
    let (served, called) = within("the Walk goal and its result", futures::future::join(serve, call)).await?;
    assert_eq!(served?, Some(WalkGoal { steps: -3 }));
    assert_eq!(called?, (true, result));
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn service_and_topic_round_trip() -> Result<(), String> {
    let mut node = test_node("rcp_msgs_service_test", 1)?;
    let service = name("list_grab_strategies")?;
    let server = ros::create_server::<ListGrabStrategiesService>(&mut node, &service, service_qos(), service_qos())
        .map_err(|e| format!("{e:?}"))?;
    let client = ros::create_client::<ListGrabStrategiesService>(&mut node, &service, service_qos(), service_qos())
        .map_err(|e| format!("{e:?}"))?;
    let response: ListGrabStrategiesResponse = sample(5).map_err(|e| e.to_string())?;

    let serve = async {
        let (id, request) = server.async_receive_request().await.map_err(|e| format!("{e:?}"))?;
        server.async_send_response(id, response.clone()).await.map_err(|e| format!("{e:?}"))?;
        Ok::<_, String>(request)
    };
    let call = async {
        matched(|| client.wait_for_service(&node)).await;
        client
            .async_call_service(ListGrabStrategiesRequest { object_id: "antenna".into() })
            .await
            .map_err(|e| format!("{e:?}"))
    };
    let (served, called) = within("the service call", futures::future::join(serve, call)).await?;
    assert_eq!(served?.object_id, "antenna");
    assert_eq!(called?, response);

    let topic = ros::create_topic::<JointState>(&node, &name("joint_states")?, &reliable()).map_err(|e| format!("{e:?}"))?;
    let publisher = node.create_publisher::<JointState>(&topic, None).map_err(|e| format!("{e:?}"))?;
    let subscription = node.create_subscription::<JointState>(&topic, None).map_err(|e| format!("{e:?}"))?;
    let sent: JointState = sample(6).map_err(|e| e.to_string())?;
    // Volatile topics drop what is sent before the match: publish until a sample arrives.
    let received = within("a JointState sample", async {
        loop {
            publisher.async_publish(sent.clone()).await.map_err(|e| format!("{e:?}"))?;
            if let Ok(Ok((msg, _info))) = tokio::time::timeout(Duration::from_millis(200), subscription.async_take()).await {
                return Ok::<_, String>(msg);
            }
        }
    })
    .await??;
    assert_eq!(received, sent);
    Ok(())
}
