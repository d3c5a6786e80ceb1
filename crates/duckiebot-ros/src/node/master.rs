//! The master's XML-RPC: the parameter server's values, and what the
//! master knows of this node's name.

use std::time::Duration;

/// One XML-RPC call to the master, as `caller`, with `arg` after the
/// caller's name: its status code and value (`None`: no answer in 2 s).
async fn master_call(
    http: &reqwest::Client,
    master: &str,
    method: &str,
    caller: &str,
    arg: &str,
) -> Option<(i32, serde_xmlrpc::Value)> {
    use serde_xmlrpc::Value;
    let body = serde_xmlrpc::request_to_string(
        method,
        vec![Value::String(caller.into()), Value::String(arg.into())],
    )
    .ok()?;
    let send = http
        .post(master)
        .body(body)
        .timeout(Duration::from_secs(2))
        .send();
    let text = send.await.ok()?.text().await.ok()?;
    let (code, _, value): (i32, String, Value) = serde_xmlrpc::response_from_str(&text).ok()?;
    Some((code, value))
}

/// The parameter server's value of `key`, as text (`None` when unset or
/// the master does not answer).
pub(super) async fn server_param(
    http: &reqwest::Client,
    master: &str,
    caller: &str,
    key: &str,
) -> Option<String> {
    use serde_xmlrpc::Value;
    fn as_text(v: Value) -> String {
        match v {
            Value::Int(i) => i.to_string(),
            Value::Int64(i) => i.to_string(),
            Value::Bool(b) => b.to_string(),
            Value::String(s) => s,
            Value::Double(d) => d.to_string(),
            // (A list, as `[1e-5, 1e-5]`: YAML reads 1e-5 as text.)
            Value::Array(a) => a.into_iter().map(as_text).collect::<Vec<_>>().join(","),
            _ => "(a dictionary, a date or binary data)".into(),
        }
    }
    match master_call(http, master, "getParam", caller, key).await? {
        (1, value) => Some(as_text(value)),
        _ => None,
    }
}

/// What the master knows of this node's name.
#[derive(Debug, PartialEq)]
pub(super) enum Known {
    /// This node, at its URI.
    Us,
    /// Nothing: the master restarted.
    Nothing,
    /// Another node took the name (ROS's rule: this one goes).
    Other(String),
}

/// What the master says of the node `node` at `uri` (`None`: no answer).
pub(super) async fn registered(
    http: &reqwest::Client,
    master: &str,
    node: &str,
    uri: &str,
) -> Option<Known> {
    use serde_xmlrpc::Value;
    Some(
        match master_call(http, master, "lookupNode", node, node).await? {
            (1, Value::String(u)) if u == uri => Known::Us,
            (1, Value::String(u)) => Known::Other(u),
            _ => Known::Nothing,
        },
    )
}
