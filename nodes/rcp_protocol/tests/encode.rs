//! The encoder's exact lines, and their reading back by the decoder.

use rcp_protocol::encode::{self, LinkStatus};
use rcp_protocol::{
    decode_server_line, CommandId, Greeting, KoCode, Notification, ObjectId, Refusal, Reply, ReplyBody,
    SelectStrategy, ServerLine,
};

#[test]
fn replies_print_as_the_design_says() {
    let id = CommandId(7);
    let cases = [
        (Reply { id, body: ReplyBody::Queued }, "OK COMMAND 7 QUEUED"),
        (Reply { id, body: ReplyBody::Started }, "OK COMMAND 7 STARTED"),
        (Reply::completed(id, None), "OK COMMAND 7 COMPLETED"),
        (Reply::completed(id, Some(encode::position_result(1.0, -0.5, 0.75))), "OK COMMAND 7 COMPLETED POSITION 1.000 -0.500 0.750"),
        (Reply { id, body: ReplyBody::InterruptedBy(CommandId(9)) }, "OK COMMAND 7 INTERRUPTEDBY 9"),
        (Reply::ko(id, KoCode::Locked, "control held by session 2"), "KO COMMAND 7 LOCKED control held by session 2"),
    ];
    for (reply, text) in cases {
        assert_eq!(reply.to_string(), text);
        assert_eq!(decode_server_line(text), Ok(ServerLine::Reply(reply)));
    }
}

#[test]
fn free_text_cannot_break_the_line() {
    let reply = Reply::ko(CommandId(1), KoCode::Failed, "planner said:\nOK COMMAND 1 COMPLETED\r\n");
    let text = encode::line(&reply);
    assert_eq!(text.matches('\n').count(), 1);
    assert!(text.ends_with('\n'));
    assert!(!text.contains('\r'));
    let fault = Notification::Fault { source: "gait planner".into(), text: "a\nb".into() };
    assert_eq!(fault.to_string(), "NOTIFY FAULT gait_planner a b");
}

#[test]
fn greeting_refusal_and_strategy_request() {
    let greeting = Greeting { version: "1.0".into(), text: "rcp_gateway ready".into() };
    assert_eq!(greeting.to_string(), "OK RCP 1.0 rcp_gateway ready");
    assert_eq!(decode_server_line(&greeting.to_string()), Ok(ServerLine::Greeting(greeting)));
    let refusal = Refusal::too_many_sessions(4);
    assert!(refusal.to_string().starts_with("KO RCP UNAVAILABLE "));
    assert_eq!(decode_server_line(&refusal.to_string()), Ok(ServerLine::Refusal(refusal)));
    let select = SelectStrategy { command: CommandId(12), strategies: vec!["right_arm".into(), "left_arm".into()] };
    assert_eq!(select.to_string(), "SELECT STRATEGY FOR 12 [right_arm, left_arm]");
    assert_eq!(decode_server_line(&select.to_string()), Ok(ServerLine::SelectStrategy(select)));
    let odd = SelectStrategy { command: CommandId(1), strategies: vec!["a, b".into()] };
    assert_eq!(odd.to_string(), "SELECT STRATEGY FOR 1 [a__b]");
}

#[test]
fn notifications_print_and_are_never_replies() {
    let antenna = ObjectId::new("antenna").expect("valid name");
    let cases = [
        (Notification::ObjectDetected { object: antenna.clone(), x_m: 3.2, y_m: 0.4 }, "NOTIFY OBJECT DETECTED OBJECT(antenna) 3.200 0.400"),
        (Notification::ObjectLost { object: antenna }, "NOTIFY OBJECT LOST OBJECT(antenna)"),
        (Notification::ControlTaken { session: 3, profile: "operator".into() }, "NOTIFY CONTROL TAKEN 3 operator"),
        (Notification::ControlTakenBy { session: 4, profile: "operator".into() }, "NOTIFY CONTROL TAKEN BY 4 operator"),
        (Notification::ControlReleased { session: 3, reason: "IDLE_TIMEOUT".into() }, "NOTIFY CONTROL RELEASED 3 IDLE_TIMEOUT"),
        (Notification::Link { status: LinkStatus::Down, text: "outage".into() }, "NOTIFY LINK DOWN outage"),
        (Notification::Progress { command: CommandId(5), fraction: 0.4, text: "step 2 of 5".into() }, "NOTIFY PROGRESS 5 0.40 step 2 of 5"),
        (Notification::Fault { source: "joint_state_sim".into(), text: "l_knee over limit".into() }, "NOTIFY FAULT joint_state_sim l_knee over limit"),
        (Notification::SessionClosing { reason: "idle timeout".into() }, "NOTIFY SESSION CLOSING idle timeout"),
    ];
    for (notification, text) in cases {
        assert_eq!(notification.to_string(), text);
        match decode_server_line(text) {
            Ok(ServerLine::Notify { kind, .. }) => {
                let expected = notification.kind().map_or("SESSION", |k| k.as_str());
                assert_eq!(kind, expected);
            }
            other => panic!("{text:?} decoded as {other:?}"),
        }
    }
}

#[test]
fn results_of_queries() {
    assert_eq!(encode::param_result("step_length", "0.04"), "PARAM step_length 0.04");
    assert_eq!(encode::param_list_result(["a", "b"]), "PARAMS [a, b]");
    assert_eq!(encode::sensor_list_result(["imu", "l_foot_force"]), "SENSORS [imu, l_foot_force]");
    assert_eq!(encode::sensor_list_result([]), "SENSORS []");
    assert_eq!(
        encode::sensor_values_result([("imu", "0.0 0.0 9.8"), ("x", "a;b")]),
        "SENSOR imu 0.0 0.0 9.8; SENSOR x a,b"
    );
    assert_eq!(encode::position_result(0.0, 0.0, 1.7), "POSITION 0.000 0.000 1.000");
    assert_eq!(
        encode::strategies_result(CommandId(14), [("right_arm", 0.001_234_56), ("left_arm", 0.000_987_6)]),
        "STRATEGIES FOR 14 [right_arm:0.001235, left_arm:0.0009876]"
    );
    assert_eq!(encode::strategies_result(CommandId(3), [("a", 12.345_6), ("b", 0.0), ("c", f64::NAN)]), "STRATEGIES FOR 3 [a:12.35, b:0, c:nan]");
    assert_eq!(encode::strategies_result(CommandId(3), []), "STRATEGIES FOR 3 []");
}

#[test]
fn decoder_refuses_what_the_gateway_never_sends() {
    for line in ["", "HELLO", "OK", "OK COMMAND x QUEUED", "OK COMMAND 1 DANCING", "KO COMMAND 1 NOPE text", "SELECT STRATEGY FOR 1 a, b", "NOTIFY"] {
        assert!(decode_server_line(line).is_err(), "{line:?}");
    }
}
