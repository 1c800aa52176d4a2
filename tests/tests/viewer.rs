//! End-to-end: the live view. `arm launch sim --view` in realtime, a Foxglove WebSocket client
//! (subprotocol `foxglove.sdk.v1`, the name the `foxglove` crate negotiates for the
//! `foxglove.websocket.v1` messages; spoken here by hand over tungstenite) subscribes to the
//! joint state and the arm's frames, and what it receives is checked against the recording.
//!
//! Nothing here asserts a duration: the socket's read timeout only keeps a broken run from
//! hanging the test (it then fails on what it did not receive).

use arm_interfaces::JointState;
use arm_recording::{read_run, CdrFields, Recordable};
use arm_tests::{text, wait_output, World};
use std::collections::BTreeMap;
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::Duration;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The subprotocol of the Foxglove WebSocket protocol.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// Opcode of a binary "message data" frame.
const MESSAGE_DATA: u8 = 0x01;

/// The run directory's ready file of the viewer, once it is there (`None` if `arm` exited
/// before).
fn wait_for_viewer(w: &mut World) -> Option<(PathBuf, u16)> {
    loop {
        if let Some(dir) = w.run_dirs().pop() {
            let ready = dir.join("viewer.json");
            if let Ok(t) = std::fs::read_to_string(&ready) {
                let v: serde_json::Value = serde_json::from_str(&t).expect("viewer.json is JSON");
                let port = v["port"].as_u64().expect("a port in viewer.json") as u16;
                return Some((dir, port));
            }
        }
        let child = w.children_mut().last_mut().unwrap();
        if child.try_wait().unwrap().is_some() {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Connects with the Foxglove subprotocol.
fn connect(port: u16) -> WebSocket<TcpStream> {
    let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the viewer");
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", SUBPROTOCOL.parse().unwrap());
    let (ws, resp) = tungstenite::client(req, stream).expect("WebSocket handshake");
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap().to_string()),
        Some(SUBPROTOCOL.to_string())
    );
    ws
}

/// One advertised channel.
#[derive(Debug, Clone)]
struct Advertised {
    id: u64,
    encoding: String,
    schema_name: String,
    schema: String,
    schema_encoding: String,
}

/// Reads until the channels `topics` are advertised; returns every advertised channel by topic.
fn wait_for_channels(
    ws: &mut WebSocket<TcpStream>,
    topics: &[&str],
) -> BTreeMap<String, Advertised> {
    let mut channels = BTreeMap::new();
    while !topics.iter().all(|t| channels.contains_key(*t)) {
        let msg = ws.read().expect("the viewer advertises its channels");
        let Message::Text(t) = msg else { continue };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
        if v["op"] != "advertise" {
            continue;
        }
        for c in v["channels"].as_array().unwrap() {
            let s = |k: &str| c[k].as_str().unwrap_or_default().to_string();
            channels.insert(
                s("topic"),
                Advertised {
                    id: c["id"].as_u64().unwrap(),
                    encoding: s("encoding"),
                    schema_name: s("schemaName"),
                    schema: s("schema"),
                    schema_encoding: s("schemaEncoding"),
                },
            );
        }
    }
    channels
}

/// A realtime run with the viewer: a client subscribed to the joint state receives states that
/// are, byte for byte, the recording's CDR messages of the same seq, one per loop tick (seq +1
/// each, no decimation by default), and the arm's frame transforms.
#[test]
fn a_foxglove_client_receives_the_recorded_joint_states_at_the_loops_rate() {
    let mut w = World::new("viewer");
    let mut cmd = w.arm();
    cmd.args([
        "launch",
        "sim",
        "--quiet",
        "--no-report",
        "--mode",
        "realtime",
    ])
    .args(["--view", "--view-port", "0"])
    .args(w.launch_args())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    w.spawn(cmd);
    let Some((run_dir, port)) = wait_for_viewer(&mut w) else {
        let out = wait_output(w.children_mut().last_mut().unwrap());
        panic!("arm exited before the viewer was ready:\n{}", text(&out));
    };

    let mut ws = connect(port);
    let state_topic = JointState::TOPIC;
    let channels = wait_for_channels(&mut ws, &[state_topic, "rbf-arm/tf"]);
    let state_ch = &channels[state_topic];
    assert_eq!(
        (
            state_ch.encoding.as_str(),
            state_ch.schema_encoding.as_str()
        ),
        ("cdr", "ros2msg")
    );
    assert_eq!(state_ch.schema_name, JointState::SCHEMA_NAME);
    assert_eq!(state_ch.schema, JointState::schema_text());
    for t in [
        "rbf-arm/joint_command",
        "rbf-arm/planner_status",
        "rbf-arm/diagnostics",
        "rbf-arm/desired",
        "rbf-arm/tracking_error",
    ] {
        assert_eq!(
            channels.get(t).map(|c| c.encoding.as_str()),
            Some("cdr"),
            "{t}"
        );
    }
    let tf = &channels["rbf-arm/tf"];
    assert_eq!(tf.schema_name, "foxglove.FrameTransforms");
    assert_eq!(
        channels["rbf-arm/scene"].schema_name,
        "foxglove.SceneUpdate"
    );

    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [
            { "id": 1, "channelId": state_ch.id },
            { "id": 2, "channelId": tf.id },
        ],
    });
    ws.send(Message::Text(subscribe.to_string().into()))
        .unwrap();

    // Until the viewer stops at the end of the run (the server closes the connection).
    let mut states: Vec<Vec<u8>> = Vec::new();
    let mut frames = 0usize;
    while let Ok(msg) = ws.read() {
        let Message::Binary(b) = msg else { continue };
        if b.len() < 13 || b[0] != MESSAGE_DATA {
            continue;
        }
        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let payload = b[13..].to_vec();
        match sub {
            1 => states.push(payload),
            2 => frames += usize::from(!payload.is_empty()),
            _ => {}
        }
    }
    let out = wait_output(w.children_mut().last_mut().unwrap());
    let log = text(&out);
    // Reached, not reached (a loaded machine in realtime) or unhealthy: the run itself ended.
    assert!(
        matches!(out.status.code(), Some(0 | 1 | 4)),
        "arm launch: {:?}\n{log}",
        out.status
    );
    assert!(!log.contains("the viewer exited"), "{log}");

    let run = read_run(&run_dir.join("recording.mcap")).expect("the run's recording");
    let recorded: BTreeMap<u64, &JointState> =
        run.states.iter().map(|s| (s.msg.seq, &s.msg)).collect();
    // (The viewer starts after the recorder and stops before it: every forwarded state should
    // be recorded; states older than the recording's first would not be comparable.)
    let first_recorded = *recorded.keys().next().expect("recorded states");
    let mut seqs = Vec::with_capacity(states.len());
    let mut buf = Vec::new();
    for payload in &states {
        let live = JointState::decode(payload).expect("a CDR JointState");
        if live.seq < first_recorded {
            continue;
        }
        let rec = recorded
            .get(&live.seq)
            .unwrap_or_else(|| panic!("state {} is not in the recording", live.seq));
        buf.clear();
        rec.encode(&mut buf);
        assert_eq!(
            &buf, payload,
            "state {}: live bytes differ from the recording",
            live.seq
        );
        seqs.push(live.seq);
    }
    assert!(
        seqs.len() >= 1000,
        "{} joint states of the recording received over the run (recorded {})",
        seqs.len(),
        run.states.len()
    );
    // The loop's rate: consecutive states, seq +1 each (a slow moment may drop a few).
    let steps = seqs.windows(2).filter(|p| p[1] == p[0] + 1).count();
    let pairs = seqs.len() - 1;
    assert!(
        steps * 10 >= pairs * 9,
        "only {steps} of {pairs} consecutive received states are one tick apart"
    );
    assert!(frames > 0, "no frame transforms received");
}
