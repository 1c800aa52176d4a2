//! A minimal Foxglove WebSocket client (subprotocol `foxglove.sdk.v1`): connects to a viewer,
//! subscribes to every advertised channel and prints, once the server closes the connection,
//! how many messages and bytes arrived per topic. For a smoke test without Foxglove and for
//! measuring the viewer's cost with a client streaming everything.
//!
//! ```sh
//! cargo run -p arm-viewer --example ws_client -- ws://127.0.0.1:8765
//! ```

use std::collections::BTreeMap;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let url = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "ws://127.0.0.1:8765".into());
    let mut req = url.as_str().into_client_request()?;
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse()?);
    let (mut ws, _) = tungstenite::connect(req)?;
    let mut topics: BTreeMap<u64, String> = BTreeMap::new();
    let mut counts: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    while let Ok(msg) = ws.read() {
        match msg {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str())?;
                if v["op"] != "advertise" {
                    continue;
                }
                let mut subs = Vec::new();
                for c in v["channels"].as_array().into_iter().flatten() {
                    let id = c["id"].as_u64().unwrap_or_default();
                    topics.insert(id, c["topic"].as_str().unwrap_or("?").to_string());
                    subs.push(serde_json::json!({ "id": id, "channelId": id }));
                }
                let sub = serde_json::json!({ "op": "subscribe", "subscriptions": subs });
                ws.send(Message::Text(sub.to_string().into()))?;
            }
            Message::Binary(b) if b.len() >= 13 && b[0] == 0x01 => {
                let id = u32::from_le_bytes(b[1..5].try_into()?) as u64;
                let topic = topics.get(&id).cloned().unwrap_or_else(|| id.to_string());
                let e = counts.entry(topic).or_default();
                e.0 += 1;
                e.1 += (b.len() - 13) as u64;
            }
            _ => {}
        }
    }
    for (topic, (n, bytes)) in counts {
        println!("{topic}: {n} messages, {bytes} bytes");
    }
    Ok(())
}
