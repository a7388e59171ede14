//! The gateway over real TCP (port 0) with several concurrent clients and a robot double. The module
//! `rosbridge_failures` holds one test per failure that rosbridge users report.

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{body_of, id_of, start, test_config, Client, WAIT};
use rcp_gateway::{ChannelTranscript, Direction, NoTranscript, RobotEvent};
use rcp_protocol::{KoCode, ReplyBody};

fn ko(body: &ReplyBody) -> KoCode {
    match body {
        ReplyBody::Ko { code, .. } => *code,
        other => panic!("expected KO, got {other:?}"),
    }
}

#[tokio::test]
async fn lock_contention_between_concurrent_operators() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut clients = Vec::new();
    for _ in 0..4 {
        clients.push(Client::connected(gw.addr, "operator").await);
    }
    for c in &mut clients {
        c.send("CONTROL BEGIN").await;
    }
    let mut winners = Vec::new();
    for (i, c) in clients.iter_mut().enumerate() {
        let reply = c.next_reply("the reply to CONTROL BEGIN").await;
        match body_of(&reply) {
            ReplyBody::Completed(None) => winners.push(i),
            body => assert_eq!(ko(&body), KoCode::Locked, "{reply}"),
        }
    }
    assert_eq!(winners.len(), 1, "exactly one session gets control");
    let loser = (winners[0] + 1) % clients.len();
    clients[loser].send("MOVE WALKING FORWARD 2 STEPS").await;
    let reply = clients[loser].next_reply("the reply to MOVE").await;
    assert_eq!(ko(&body_of(&reply)), KoCode::Locked);
    assert!(reply.contains("holds control"), "{reply}");
    let reply = clients[loser].ask("QUERY POSITION").await;
    assert_eq!(body_of(&reply), ReplyBody::Completed(Some("POSITION 1.500 -0.250 0.900".into())));
}

#[tokio::test]
async fn a_dropped_connection_releases_the_lock_once_its_resume_grace_is_over() {
    let config = rcp_gateway::GatewayConfig { resume_grace_s: 0.3, ..test_config() };
    let gw = start(config, Arc::new(NoTranscript)).await;
    let mut holder = Client::connected(gw.addr, "operator").await;
    let mut other = Client::connected(gw.addr, "operator").await;
    assert!(holder.ask("CONTROL BEGIN").await.contains("COMPLETED"));
    let taken = other.line("NOTIFY CONTROL TAKEN").await;
    assert!(taken.starts_with("NOTIFY CONTROL TAKEN "), "{taken}");
    assert_eq!(ko(&body_of(&other.ask("CONTROL BEGIN").await)), KoCode::Locked);
    drop(holder);
    let released = other.line("NOTIFY CONTROL RELEASED").await;
    assert!(released.starts_with("NOTIFY CONTROL RELEASED ") && released.ends_with("DROPPED"), "{released}");
    assert!(other.ask("CONTROL BEGIN").await.contains("COMPLETED"));
}

#[tokio::test]
async fn direct_stop_interrupts_the_current_motion_and_the_queue() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut op = Client::connected(gw.addr, "operator").await;
    op.ask("CONTROL BEGIN").await;
    let walk = id_of(&op.ask("MOVE WALKING FORWARD 10 STEPS").await);
    assert_eq!(gw.robot.next_goal().await.id, walk);
    assert_eq!(op.reply_for(walk, "STARTED of the walk").await, ReplyBody::Started);
    let turn = id_of(&op.ask("MOVE TURNING LEFT 90 DEGREES").await);
    let goto = id_of(&op.ask("GOTO OBJECT(antenna)").await);
    op.send("DIRECT STOP").await;
    let mut lines = Vec::new();
    for _ in 0..4 {
        lines.push(op.line("the replies to DIRECT STOP").await);
    }
    let stop = rcp_protocol::CommandId(goto.0 + 1);
    let expect = [
        format!("OK COMMAND {turn} INTERRUPTEDBY {stop}"),
        format!("OK COMMAND {goto} INTERRUPTEDBY {stop}"),
        format!("OK COMMAND {walk} INTERRUPTEDBY {stop}"),
        format!("OK COMMAND {stop} COMPLETED"),
    ];
    assert_eq!(lines, expect);
    // The queue is empty and the robot idle: a new motion starts at once.
    let next = id_of(&op.ask("MOVE HEAD UP 10 DEGREES").await);
    assert_eq!(gw.robot.next_goal().await.id, next);
}

#[tokio::test]
async fn motions_report_queued_started_completed_and_combine_runs_alongside() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut op = Client::connected(gw.addr, "operator").await;
    op.ask("CONTROL BEGIN").await;
    let walk = id_of(&op.ask("MOVE WALKING FORWARD 3 STEPS").await);
    gw.robot.next_goal().await;
    assert_eq!(op.reply_for(walk, "STARTED").await, ReplyBody::Started);
    op.send("COMBINE MOVE HEAD LEFT 30 DEGREES").await;
    let head = gw.robot.next_goal().await.id;
    assert_eq!(op.reply_for(head, "STARTED of the head").await, ReplyBody::Started);
    let busy = op.ask("COMBINE MOVE TURNING LEFT 30 DEGREES").await;
    assert_eq!(ko(&body_of(&busy)), KoCode::BodyBusy);
    gw.robot.finish(walk, Ok(None));
    assert_eq!(op.reply_for(walk, "COMPLETED of the walk").await, ReplyBody::Completed(None));
    gw.robot.finish(head, Ok(Some("pan 30.0".into())));
    assert_eq!(op.reply_for(head, "COMPLETED of the head").await, ReplyBody::Completed(Some("pan 30.0".into())));
}

#[tokio::test]
async fn grab_strategy_dialogue_over_tcp() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut op = Client::connected(gw.addr, "operator").await;
    op.ask("CONTROL BEGIN").await;
    let grab = id_of(&op.ask("GRAB OBJECT(antenna)").await);
    assert_eq!(op.line("SELECT STRATEGY").await, format!("SELECT STRATEGY FOR {grab} [right_arm, left_arm]"));
    assert!(op.ask(&format!("USE STRATEGY FOR {grab} left_arm")).await.ends_with("COMPLETED"));
    let goal = gw.robot.next_goal().await;
    assert_eq!((goal.id, goal.strategy.as_deref()), (grab, Some("left_arm")));
    assert_eq!(op.reply_for(grab, "STARTED of the grab").await, ReplyBody::Started);
    gw.robot.finish(grab, Ok(None));
    assert_eq!(op.reply_for(grab, "COMPLETED of the grab").await, ReplyBody::Completed(None));
}

#[tokio::test]
async fn a_planner_that_is_not_running_gives_ko_within_the_robot_timeout() {
    let config = rcp_gateway::GatewayConfig { robot_timeout_s: 0.3, ..test_config() };
    let gw = start(config, Arc::new(NoTranscript)).await;
    gw.robot.set_silent_planner(true);
    let mut op = Client::connected(gw.addr, "operator").await;
    op.ask("CONTROL BEGIN").await;
    let began = Instant::now();
    let walk = id_of(&op.ask("MOVE WALKING FORWARD 1 STEPS").await);
    let body = op.reply_for(walk, "KO of a goal nobody accepts").await;
    assert_eq!(ko(&body), KoCode::Unavailable);
    assert!(began.elapsed() < Duration::from_secs(3), "took {:?}", began.elapsed());
    // And the queue moves on.
    gw.robot.set_silent_planner(false);
    let next = id_of(&op.ask("MOVE WALKING FORWARD 1 STEPS").await);
    assert_eq!(gw.robot.next_goal().await.id, next);
}

#[tokio::test]
async fn crlf_telnet_style_session() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut c = Client::open(gw.addr).await;
    // Typed in pieces, as a terminal sends them, with CRLF endings and odd spacing and case.
    c.send_raw(b"conn").await;
    c.send_raw(b"ect   Observer\r").await;
    c.send_raw(b"\n").await;
    assert!(c.line("the CONNECT reply").await.contains("COMPLETED SESSION"));
    c.send_raw(b"query position\r\nQuery Sensor [imu]\r\n").await;
    assert!(c.line("position").await.ends_with("COMPLETED POSITION 1.500 -0.250 0.900"));
    assert!(c.line("sensor").await.ends_with("COMPLETED SENSOR imu 0.00 0.00 9.81"));
    let reply = c.ask("\r").await;
    assert_eq!(ko(&body_of(&reply)), KoCode::EmptyLine);
    assert!(c.ask("DISCONNECT\r").await.ends_with("COMPLETED"));
    assert!(c.closed("after DISCONNECT").await.is_empty());
}

#[tokio::test]
async fn an_overlong_line_is_answered_and_discarded_and_the_session_goes_on() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut c = Client::connected(gw.addr, "observer").await;
    let mut long = b"SET x ".to_vec();
    long.extend(std::iter::repeat_n(b'x', 5000));
    c.send_raw(&long).await;
    let reply = c.line("KO for the overlong line").await;
    assert_eq!(ko(&body_of(&reply)), KoCode::LineTooLong);
    // Its rest is discarded up to the newline, and the next line is read normally.
    c.send_raw(&[b'y'; 3000]).await;
    c.send_raw(b"\nQUERY POSITION\n").await;
    assert!(c.line("the reply after the overlong line").await.contains("COMPLETED POSITION"));
    // Exactly at the limit is fine.
    let at_limit = format!("SET a {}", "v".repeat(1024 - 6));
    let reply = c.ask(&at_limit).await;
    assert_eq!(ko(&body_of(&reply)), KoCode::Forbidden);
}

#[tokio::test]
async fn malformed_lines_never_close_the_session() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut c = Client::connected(gw.addr, "observer").await;
    let garbage: [&[u8]; 10] = [
        b"\xff\xfe\xfd",
        b"\0\0\0",
        b"FLY ME TO THE MOON",
        b"MOVE WALKING FORWARD -1 STEPS",
        b"GOTO OBJECT(",
        b"QUERY SENSOR [",
        b"USE STRATEGY FOR x y",
        b"SELECT STRATEGY FOR 1 [a]",
        b"COMBINE COMBINE STOP",
        b"   ",
    ];
    let mut ids = Vec::new();
    for line in garbage {
        let mut bytes = line.to_vec();
        bytes.push(b'\n');
        c.send_raw(&bytes).await;
        let reply = c.line(&format!("the KO for {line:?}")).await;
        assert!(reply.starts_with("KO COMMAND "), "{line:?} -> {reply}");
        ids.push(id_of(&reply));
    }
    ids.dedup();
    assert_eq!(ids.len(), garbage.len(), "each line has its own id");
    assert!(c.ask("QUERY POSITION").await.contains("COMPLETED POSITION"));
}

#[tokio::test]
async fn session_limit_refuses_with_a_line() {
    let config = rcp_gateway::GatewayConfig { max_sessions: 2, ..test_config() };
    let gw = start(config, Arc::new(NoTranscript)).await;
    // Authenticated: an unauthenticated one would make room for the next connection (issue 15); of two slots,
    // one may be an observer's (a quarter, rounded up to one).
    let _a = Client::connected(gw.addr, "observer").await;
    let b = Client::connected(gw.addr, "operator").await;
    let stream = tokio::net::TcpStream::connect(gw.addr).await.expect("connects");
    let mut reader = tokio::io::BufReader::new(stream);
    let mut line = String::new();
    tokio::time::timeout(WAIT, tokio::io::AsyncBufReadExt::read_line(&mut reader, &mut line))
        .await
        .expect("the refusal arrives")
        .expect("reads");
    assert!(line.starts_with("KO RCP UNAVAILABLE "), "{line}");
    // A freed place can be taken again.
    drop(b);
    let deadline = Instant::now() + WAIT;
    loop {
        let stream = tokio::net::TcpStream::connect(gw.addr).await.expect("connects");
        let mut reader = tokio::io::BufReader::new(stream);
        let mut line = String::new();
        let _ = tokio::time::timeout(WAIT, tokio::io::AsyncBufReadExt::read_line(&mut reader, &mut line)).await;
        if line.starts_with("OK RCP ") {
            break;
        }
        assert!(Instant::now() < deadline, "the closed session's place was never freed");
        tokio::task::yield_now().await;
    }
}

#[tokio::test]
async fn idle_sessions_are_told_and_closed() {
    let config = rcp_gateway::GatewayConfig { idle_timeout_s: 0.3, ..test_config() };
    let gw = start(config, Arc::new(NoTranscript)).await;
    let mut c = Client::connected(gw.addr, "operator").await;
    c.ask("CONTROL BEGIN").await;
    let rest = c.closed("idle session").await;
    assert_eq!(rest, vec!["NOTIFY SESSION CLOSING idle timeout; RESUME within 300 s keeps the session"]);
}

#[tokio::test]
async fn a_session_resumed_on_a_new_connection_keeps_its_lock_and_gets_what_it_missed() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut holder = Client::open(gw.addr).await;
    let answer = holder.ask("CONNECT operator hoap3").await;
    let token = answer.split(" TOKEN ").nth(1).expect("a token").to_owned();
    holder.ask("CONTROL BEGIN").await;
    let walk = id_of(&holder.ask("MOVE WALKING FORWARD 10 STEPS").await);
    assert_eq!(gw.robot.next_goal().await.id, walk);
    assert_eq!(holder.reply_for(walk, "STARTED of the walk").await, ReplyBody::Started);
    drop(holder);
    let mut other = Client::connected(gw.addr, "operator").await;
    assert_eq!(ko(&body_of(&other.ask("CONTROL BEGIN").await)), KoCode::Locked);
    let mut again = Client::open(gw.addr).await;
    let resumed = again.ask(&format!("CONNECT operator hoap3 RESUME {token}")).await;
    assert!(resumed.contains(" PROFILE operator CONTROL TOKEN ") && resumed.contains(" RESUMED "), "{resumed}");
    // The lock is the session's still, on its new connection.
    assert!(again.ask("CONTROL BEGIN").await.ends_with("COMPLETED already in control"));
    assert_eq!(ko(&body_of(&other.ask("CONTROL BEGIN").await)), KoCode::Locked);
}

#[tokio::test]
async fn notifications_reach_the_sessions_that_chose_them() {
    let gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut wants = Client::connected(gw.addr, "observer").await;
    let mut not = Client::connected(gw.addr, "observer").await;
    assert!(wants.ask("SUBSCRIBE OBJECT").await.ends_with("SUBSCRIBED [OBJECT, CONTROL, LINK, FAULT]"));
    assert!(not.ask("UNSUBSCRIBE ALL").await.ends_with("SUBSCRIBED []"));
    let object = rcp_protocol::ObjectId::new("antenna").expect("valid");
    gw.robot.emit(RobotEvent::ObjectDetected { object, x_m: 4.0, y_m: 0.5 });
    assert_eq!(wants.line("the object notification").await, "NOTIFY OBJECT DETECTED OBJECT(antenna) 4.000 0.500");
    // The other session got nothing before its own reply.
    assert!(not.ask("QUERY POSITION").await.starts_with("OK COMMAND"));
}

#[tokio::test]
async fn transcript_holds_every_line_with_ids_and_no_secret() {
    let (sink, mut entries) = ChannelTranscript::new(64);
    let gw = start(test_config(), Arc::new(sink)).await;
    let mut c = Client::connected(gw.addr, "operator").await;
    let reply = c.ask("QUERY POSITION").await;
    let id = id_of(&reply);
    let mut seen = Vec::new();
    let opened = tokio::time::timeout(WAIT, entries.recv()).await.expect("transcript entries arrive").expect("open");
    assert_eq!((opened.direction, opened.command), (Direction::In, None));
    assert!(opened.text.starts_with("<connection from 127.0.0.1:"), "the peer address first: {}", opened.text);
    while seen.len() < 5 {
        let entry = tokio::time::timeout(WAIT, entries.recv()).await.expect("transcript entries arrive").expect("open");
        seen.push(entry);
    }
    assert_eq!(seen[0].direction, Direction::Out);
    assert!(seen[0].text.starts_with("OK RCP"));
    assert_eq!((seen[1].direction, seen[1].text.as_str()), (Direction::In, "CONNECT operator ***"));
    assert_eq!(seen[2].direction, Direction::Out);
    assert_eq!((seen[3].direction, seen[3].command, seen[3].text.as_str()), (Direction::In, Some(id), "QUERY POSITION"));
    assert_eq!((seen[4].direction, seen[4].command, seen[4].text.as_str()), (Direction::Out, Some(id), reply.as_str()));
    assert!(seen.iter().all(|e| e.session == seen[0].session && !e.text.contains("hoap3")));
}

/// Issue 15: a session beyond its line rate is read later (every line still answered, in order), and a STOP from
/// another session meanwhile goes ahead of it.
#[tokio::test]
async fn a_session_over_its_line_rate_is_read_later_and_another_sessions_stop_goes_first() {
    let config = rcp_gateway::GatewayConfig { line_rate_hz: 20.0, line_burst: 2, ..test_config() };
    let gw = start(config, Arc::new(NoTranscript)).await;
    let mut flood = Client::connected(gw.addr, "observer").await;
    let mut op = Client::connected(gw.addr, "operator").await;
    // The CONNECT took a token of the burst: let the bucket refill first.
    tokio::time::sleep(Duration::from_millis(150)).await;
    let t0 = Instant::now();
    flood.send_raw("QUERY POSITION\n".repeat(12).as_bytes()).await;
    tokio::time::sleep(Duration::from_millis(50)).await;
    let stop = op.ask("DIRECT STOP").await;
    let stopped_after = t0.elapsed();
    assert!(stop.ends_with("COMPLETED"), "{stop}");
    let mut ids = Vec::new();
    for _ in 0..12 {
        ids.push(id_of(&flood.next_reply("a throttled answer").await));
    }
    let flood_after = t0.elapsed();
    // 2 at once, then 10 at 20 a second: half a second.
    assert!(flood_after >= Duration::from_millis(450), "12 lines answered after {flood_after:?}");
    assert!(stopped_after < Duration::from_millis(250), "the STOP waited {stopped_after:?}");
    assert!(id_of(&stop) < ids[11], "the STOP was handled before the flood's last lines: {stop} vs {ids:?}");
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "in order: {ids:?}");
}

#[tokio::test]
async fn graceful_shutdown_tells_everyone_and_returns() {
    let mut gw = start(test_config(), Arc::new(NoTranscript)).await;
    let mut a = Client::connected(gw.addr, "operator").await;
    let mut b = Client::connected(gw.addr, "observer").await;
    a.ask("CONTROL BEGIN").await;
    let walk = id_of(&a.ask("MOVE WALKING FORWARD 5 STEPS").await);
    gw.robot.next_goal().await;
    let _ = gw.stop.take().map(|s| s.send(()));
    let rest = a.closed("operator at shutdown").await;
    assert!(rest.contains(&"NOTIFY SESSION CLOSING gateway shutting down".to_owned()), "{rest:?}");
    let _ = walk;
    let rest_b = b.closed("observer at shutdown").await;
    assert!(rest_b.contains(&"NOTIFY SESSION CLOSING gateway shutting down".to_owned()), "{rest_b:?}");
    let result = tokio::time::timeout(WAIT, gw.task).await.expect("run() returns after shutdown");
    assert!(matches!(result, Ok(Ok(()))), "{result:?}");
}

mod rosbridge_failures {
    //! One test per failure users of rosbridge_suite reported (its GitHub issue numbers are in each test's
    //! doc): the gateway must not repeat them.

    use super::*;

    /// rosbridge #212/#192/#385: a client that never reads made the server's buffers grow without bound; here it is
    /// dropped when its bounded queue overflows. #499: one slow socket delayed others; here the others keep their
    /// round-trip times.
    #[tokio::test]
    async fn a_slow_reader_is_dropped_and_does_not_hurt_the_others() {
        let config = rcp_gateway::GatewayConfig { output_queue_lines: 16, ..test_config() };
        let gw = start(config, Arc::new(NoTranscript)).await;
        let labels: Vec<String> = (0..10).map(|i| format!("s{i}")).collect();
        gw.robot.set_sensors(labels.iter().map(|l| (l.clone(), "v".repeat(900))).collect());
        let socket = tokio::net::TcpSocket::new_v4().expect("socket");
        socket.set_recv_buffer_size(4096).expect("small receive buffer");
        let stream = socket.connect(gw.addr).await.expect("connects");
        let mut slow = Client::over(stream).await;
        slow.ask("CONNECT observer").await;
        let query = format!("QUERY SENSOR {}\n", labels.join(" "));
        let flood = query.repeat(2000);
        let slow_writer = tokio::spawn(async move {
            // Never reads; writes until the gateway drops it.
            let _ = tokio::io::AsyncWriteExt::write_all(&mut slow.writer, flood.as_bytes()).await;
            slow
        });
        let mut fast = Client::connected(gw.addr, "observer").await;
        let mut worst = Duration::ZERO;
        for _ in 0..200 {
            let began = Instant::now();
            let reply = fast.ask("QUERY POSITION").await;
            worst = worst.max(began.elapsed());
            assert!(reply.contains("COMPLETED POSITION"), "{reply}");
        }
        assert!(worst < Duration::from_millis(500), "a fast client waited {worst:?}");
        let mut slow = tokio::time::timeout(WAIT, slow_writer).await.expect("the flood ends").expect("task");
        let answered = slow.closed("the slow reader").await.len();
        assert!(answered < 2000, "the slow reader should have been dropped, yet got {answered} lines");
        assert!(fast.ask("QUERY POSITION").await.contains("COMPLETED"));
    }

    /// rosbridge #425/#249: hangs after a network drop. Here a dropped peer frees its session and lock at once, and
    /// a silent one is closed by the idle timeout (`idle_sessions_are_told_and_closed`).
    #[tokio::test]
    async fn a_network_drop_frees_the_session_and_a_reconnect_works() {
        let config = rcp_gateway::GatewayConfig { max_sessions: 1, ..test_config() };
        let gw = start(config, Arc::new(NoTranscript)).await;
        let mut c = Client::connected(gw.addr, "operator").await;
        c.ask("CONTROL BEGIN").await;
        drop(c);
        let deadline = Instant::now() + WAIT;
        let mut again = loop {
            let stream = tokio::net::TcpStream::connect(gw.addr).await.expect("connects");
            let (r, w) = stream.into_split();
            let mut reader = tokio::io::BufReader::new(r);
            let mut line = String::new();
            let _ = tokio::time::timeout(WAIT, tokio::io::AsyncBufReadExt::read_line(&mut reader, &mut line)).await;
            if line.starts_with("OK RCP") {
                break Client { reader, writer: w, greeting: line };
            }
            assert!(Instant::now() < deadline, "reconnect kept being refused");
        };
        // The slot is free at once; the session (and its lock) waits for its resume, so a new session of
        // another operator finds the lock held, and CONTROL TAKE is how it gets it.
        assert!(again.ask("CONNECT operator hoap3").await.contains("COMPLETED"));
        assert_eq!(ko(&body_of(&again.ask("CONTROL BEGIN").await)), KoCode::Locked);
        assert!(again.ask("CONTROL TAKE").await.contains("COMPLETED TAKEN FROM "), "the lock was not taken");
    }

    /// rosbridge #29/#222/#860: no working authentication or roles.
    #[tokio::test]
    async fn profiles_need_their_secret_and_observers_cannot_control() {
        let gw = start(test_config(), Arc::new(NoTranscript)).await;
        let mut c = Client::open(gw.addr).await;
        assert_eq!(ko(&body_of(&c.ask("CONNECT operator guess").await)), KoCode::BadSecret);
        assert_eq!(ko(&body_of(&c.ask("MOVE WALKING FORWARD 1 STEPS").await)), KoCode::NotConnected);
        assert!(c.ask("CONNECT observer").await.contains("PROFILE observer QUERY"));
        assert_eq!(ko(&body_of(&c.ask("CONTROL BEGIN").await)), KoCode::Forbidden);
        assert_eq!(ko(&body_of(&c.ask("STOP").await)), KoCode::Forbidden);
    }

    /// rosbridge #551: failures that pass silently. Here every line gets an answer, including those the robot
    /// side cannot serve.
    #[tokio::test]
    async fn nothing_fails_silently() {
        let gw = start(test_config(), Arc::new(NoTranscript)).await;
        let mut c = Client::connected(gw.addr, "operator").await;
        c.ask("CONTROL BEGIN").await;
        for (line, code) in [
            ("QUERY PARAM step_length", KoCode::Unavailable),
            ("QUERY SENSOR sonar", KoCode::UnknownSensor),
            ("SET step_length 1", KoCode::OutOfRange),
            ("USE STRATEGY FOR 1 left_arm", KoCode::NotWaiting),
        ] {
            assert_eq!(ko(&body_of(&c.ask(line).await)), code, "{line}");
        }
    }

    /// rosbridge #941: late clients missed latched data. Here the latest pose and sensors answer at once for a
    /// client that connects at any time.
    #[tokio::test]
    async fn a_late_client_gets_the_latest_state_at_once() {
        let gw = start(test_config(), Arc::new(NoTranscript)).await;
        let mut early = Client::connected(gw.addr, "operator").await;
        early.ask("CONTROL BEGIN").await;
        assert!(early.ask("POSITION 7.5 0.25 1").await.ends_with("COMPLETED POSITION 7.500 0.250 1.000"));
        let mut late = Client::connected(gw.addr, "observer").await;
        assert!(late.ask("QUERY POSITION").await.ends_with("POSITION 7.500 0.250 1.000"));
        assert!(late.ask("QUERY SENSOR").await.ends_with("SENSORS [imu, l_foot_force]"));
    }
}
