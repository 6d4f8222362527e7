//! The crate's one error type.

use teleswarm_proto::PeerId;

#[derive(Debug, thiserror::Error)]
pub enum NetemError {
    /// A delay process that is ill-formed or could exceed its bound.
    #[error("delay: {0}")]
    Delay(String),
    /// A loss model that is ill-formed.
    #[error("loss: {0}")]
    Loss(String),
    /// A recorded delay trace that cannot be read (the message names the file and line).
    #[error("delay trace: {0}")]
    Trace(String),
    /// One of the above, on a named directed link.
    #[error("link {from} -> {to}: {source}")]
    Link {
        from: PeerId,
        to: PeerId,
        #[source]
        source: Box<NetemError>,
    },
}

impl NetemError {
    pub(crate) fn on_link(self, from: PeerId, to: PeerId) -> NetemError {
        NetemError::Link { from, to, source: Box::new(self) }
    }
}
