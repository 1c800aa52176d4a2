//! The viewer row's client: `arm-viewer` started beside the loop and a Foxglove WebSocket
//! client in this process that subscribes to every channel it advertises and reads all it is
//! sent until the viewer stops: the loop measured while a viewer is connected and streaming.

use super::super::BenchRunError;
use super::{Proc, STARTUP_TIMEOUT};
use std::net::TcpStream;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The WebSocket subprotocol the `foxglove` crate's server speaks (the Foxglove WebSocket
/// protocol, `foxglove.websocket.v1` on the wire, under the SDK's name).
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A connected, streaming client (its reading thread).
pub struct ViewerClient {
    done: Arc<AtomicBool>,
    received: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ViewerClient {
    /// Starts `arm-viewer` on `domain` (a free port, its ready file in `log_dir`), pushes it to
    /// `procs`, connects and starts reading.
    pub fn start(
        exe: &Path,
        domain: &str,
        log_dir: &Path,
        tag: &str,
        procs: &mut Vec<Proc>,
    ) -> Result<Self, BenchRunError> {
        let ready = log_dir.join(format!("{}-viewer.json", tag.replace('/', "_")));
        let _ = std::fs::remove_file(&ready);
        let args: Vec<String> = [
            "--domain",
            domain,
            "--port",
            "0",
            "--ready-file",
            &ready.display().to_string(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        procs.push(Proc::spawn(exe, &args, log_dir, tag)?);
        let until = Instant::now() + STARTUP_TIMEOUT;
        let port = loop {
            let port = std::fs::read_to_string(&ready).ok().and_then(|t| {
                serde_json::from_str::<serde_json::Value>(&t)
                    .ok()
                    .and_then(|v| v["port"].as_u64())
            });
            if let Some(p) = port.and_then(|p| u16::try_from(p).ok()) {
                break p;
            }
            if let Some(why) = procs.last_mut().and_then(|p| p.exited()) {
                return Err(BenchRunError::Peer(why));
            }
            if Instant::now() > until {
                return Err(BenchRunError::PeerTimeout(format!(
                    "the viewer wrote no ready file within {} s",
                    STARTUP_TIMEOUT.as_secs()
                )));
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let ws = connect(port)?;
        let done = Arc::new(AtomicBool::new(false));
        let received = Arc::new(AtomicU64::new(0));
        let (d, r) = (done.clone(), received.clone());
        let thread = std::thread::Builder::new()
            .name("bench-viewer-client".into())
            .spawn(move || {
                // A client on the cabinet PC itself (here: the bench's) yields to the loop, as
                // the viewer does.
                let _ =
                    arm_runtime::realtime::lower_priority(arm_runtime::realtime::BACKGROUND_NICE);
                stream(ws, &d, &r)
            })
            .map_err(|e| BenchRunError::Io(format!("viewer client thread: {e}")))?;
        Ok(ViewerClient {
            done,
            received,
            thread: Some(thread),
        })
    }

    /// Stops reading; returns the binary messages (data) received.
    pub fn finish(mut self) -> u64 {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.received.load(Ordering::Relaxed)
    }
}

fn connect(port: u16) -> Result<WebSocket<TcpStream>, BenchRunError> {
    let err = |what: &str, e: &dyn std::fmt::Display| {
        BenchRunError::Peer(format!("viewer client: {what}: {e}"))
    };
    let stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| err("connect", &e))?;
    stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .map_err(|e| err("read timeout", &e))?;
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .map_err(|e| err("request", &e))?;
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        SUBPROTOCOL.parse().map_err(|e| err("header", &e))?,
    );
    let (ws, _) = tungstenite::client(req, stream).map_err(|e| err("handshake", &e))?;
    Ok(ws)
}

/// Subscribes to every channel as it is advertised and counts the data messages, until
/// `done` or the connection closes.
fn stream(mut ws: WebSocket<TcpStream>, done: &AtomicBool, received: &AtomicU64) {
    let mut next_id = 1u64;
    while !done.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Binary(_)) => {
                received.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Message::Text(t)) => {
                let Ok(v) = serde_json::from_str::<serde_json::Value>(t.as_str()) else {
                    continue;
                };
                if v["op"] != "advertise" {
                    continue;
                }
                let subs: Vec<serde_json::Value> = v["channels"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|c| c["id"].as_u64())
                    .map(|ch| {
                        next_id += 1;
                        serde_json::json!({ "id": next_id, "channelId": ch })
                    })
                    .collect();
                let msg = serde_json::json!({ "op": "subscribe", "subscriptions": subs });
                if ws.send(Message::Text(msg.to_string().into())).is_err() {
                    return;
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
}
