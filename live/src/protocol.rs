//! The Foxglove WebSocket protocol, subprotocol `foxglove.websocket.v1`, as far as a server that
//! only publishes needs it: the JSON operations `serverInfo`, `advertise` and `status` it sends,
//! `subscribe` and `unsubscribe` it reads, and the binary Message Data (opcode 0x01) and Time
//! (0x02) frames, their integers little-endian.

use serde::Deserialize;
use serde_json::json;

/// The WebSocket subprotocol a client must offer.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Message Data: opcode, subscription id u32, log time u64 ns, payload.
pub const OP_MESSAGE_DATA: u8 = 0x01;
/// Time: opcode, the server's time u64 ns (here: simulated time).
pub const OP_TIME: u8 = 0x02;
/// Every channel's message encoding, and its schemas' encoding.
pub const ENCODING: &str = "json";
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// One channel as advertised.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    pub schema_name: String,
    /// The JSON Schema, as text.
    pub schema: String,
}

/// `serverInfo`: the name, the `time` capability (the clients' clock follows simulated time),
/// and `metadata` (what the view serves, e.g. the run's name).
pub fn server_info(name: &str, metadata: &serde_json::Map<String, serde_json::Value>) -> String {
    json!({"op": "serverInfo", "name": name, "capabilities": ["time"], "metadata": metadata}).to_string()
}

/// `advertise` of `channels`.
pub fn advertise(channels: &[Channel]) -> String {
    let list: Vec<_> = channels
        .iter()
        .map(|c| {
            json!({"id": c.id, "topic": c.topic, "encoding": ENCODING, "schemaName": c.schema_name,
                   "schema": c.schema, "schemaEncoding": SCHEMA_ENCODING})
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

/// `status` (level 0 info, 1 warning, 2 error).
pub fn status(level: u8, message: &str) -> String {
    json!({"op": "status", "level": level, "message": message}).to_string()
}

/// A Message Data frame.
pub fn message_data(subscription: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(OP_MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&log_time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// A Time frame.
pub fn time(ns: u64) -> Vec<u8> {
    let mut f = Vec::with_capacity(9);
    f.push(OP_TIME);
    f.extend_from_slice(&ns.to_le_bytes());
    f
}

/// One subscription of a `subscribe`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub struct Subscription {
    pub id: u32,
    #[serde(rename = "channelId")]
    pub channel_id: u32,
}

/// What a client sends that this server acts on.
#[derive(Debug, Deserialize, PartialEq)]
#[serde(tag = "op")]
pub enum ClientOp {
    #[serde(rename = "subscribe")]
    Subscribe { subscriptions: Vec<Subscription> },
    #[serde(rename = "unsubscribe")]
    Unsubscribe {
        #[serde(rename = "subscriptionIds")]
        subscription_ids: Vec<u32>,
    },
}

/// A client's text message: an operation, or an error that says what is served.
pub fn parse_client(text: &str) -> Result<ClientOp, String> {
    serde_json::from_str(text).map_err(|e| {
        let op = serde_json::from_str::<serde_json::Value>(text).ok().and_then(|v| v["op"].as_str().map(String::from));
        match op {
            Some(op) if op != "subscribe" && op != "unsubscribe" => {
                format!("`{op}` is not supported: this server only publishes (subscribe, unsubscribe)")
            }
            _ => format!("not a subscribe or unsubscribe message ({e})"),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_laid_out_as_the_spec_says() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], 1);
        assert_eq!(&f[1..5], &[7, 0, 0, 0]);
        assert_eq!(&f[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&f[13..], b"{}");
        assert_eq!(time(5), [2, 5, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn client_operations_parse_and_others_are_named() {
        let s = parse_client(r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3}]}"#).unwrap();
        assert_eq!(s, ClientOp::Subscribe { subscriptions: vec![Subscription { id: 0, channel_id: 3 }] });
        let u = parse_client(r#"{"op":"unsubscribe","subscriptionIds":[0,1]}"#).unwrap();
        assert_eq!(u, ClientOp::Unsubscribe { subscription_ids: vec![0, 1] });
        let e = parse_client(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap_err();
        assert!(e.contains("`getParameters` is not supported"), "{e}");
        let e = parse_client(r#"{"op":"subscribe"}"#).unwrap_err();
        assert!(e.contains("not a subscribe"), "{e}");
    }

    #[test]
    fn an_advertisement_names_encoding_and_schema_encoding() {
        let c =
            Channel { id: 4, topic: "/scene".into(), schema_name: "foxglove.SceneUpdate".into(), schema: "{}".into() };
        let v: serde_json::Value = serde_json::from_str(&advertise(&[c])).unwrap();
        assert_eq!(v["op"], "advertise");
        assert_eq!(v["channels"][0]["id"], 4);
        assert_eq!(v["channels"][0]["encoding"], "json");
        assert_eq!(v["channels"][0]["schemaEncoding"], "jsonschema");
        assert_eq!(v["channels"][0]["schemaName"], "foxglove.SceneUpdate");
    }
}
