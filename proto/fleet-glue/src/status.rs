//! Asking the fleet's planners for their status, from any fleet process.

use crate::flags::TransportError;
use proto::keys::Keys;
use proto::msg::{self, Message, Status};
use std::time::Duration;

/// Asks every planner under `keys` for its status. Waits at most `timeout`.
pub async fn query_status(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<Vec<Status>, TransportError> {
    let selector = keys.all_statuses();
    let replies = session
        .get(selector.as_str())
        .timeout(timeout)
        .await
        .map_err(|e| TransportError::Declare {
            what: "query",
            key: selector.clone(),
            reason: e.to_string(),
        })?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => match msg::decode(&sample.payload().to_bytes()) {
                Ok(Message::Status(s)) => out.push(s),
                Ok(_) => tracing::warn!(key = %sample.key_expr(), "status reply is not a status"),
                Err(e) => {
                    tracing::warn!(key = %sample.key_expr(), error = %e, "undecodable status")
                }
            },
            Err(e) => tracing::warn!(error = ?e, "status query error"),
        }
    }
    out.sort_by(|a, b| a.planner.as_str().cmp(b.planner.as_str()));
    Ok(out)
}
