//! Key expressions of a run (DESIGN.md, "The network path"); docs/wire.md lists them for other
//! languages. Peers publish only to netem and hear only from netem.

use crate::PeerId;

#[derive(Clone, Debug)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// `run` must be a single key chunk: letters, digits, `-` and `_`.
    pub fn new(run: &str) -> Result<Self, String> {
        if run.is_empty() || !run.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(format!("run name `{run}`: use letters, digits, `-` and `_` only"));
        }
        Ok(Keys { prefix: format!("teleswarm/{run}") })
    }

    /// Peer -> netem: an envelope `src` sends to `dst`.
    pub fn tx(&self, src: PeerId, dst: PeerId) -> String {
        format!("{}/tx/{src}/{dst}", self.prefix)
    }
    pub fn tx_all(&self) -> String {
        format!("{}/tx/*/*", self.prefix)
    }
    /// Netem -> peer: envelopes delivered to `dst`.
    pub fn rx(&self, dst: PeerId) -> String {
        format!("{}/rx/{dst}", self.prefix)
    }
    /// Netem -> peer, virtual time: step through a window, with its deliveries.
    pub fn tick(&self, dst: PeerId) -> String {
        format!("{}/clock/tick/{dst}", self.prefix)
    }
    /// Peer -> netem, virtual time: stepped to t, with what the peer sent.
    pub fn done(&self, src: PeerId) -> String {
        format!("{}/clock/done/{src}", self.prefix)
    }
    pub fn done_all(&self) -> String {
        format!("{}/clock/done/*", self.prefix)
    }
    /// Virtual time, for observers: a copy of every Grant netem sends `dst`, dropped rather than
    /// waited for when an observer falls behind.
    pub fn view_grant(&self, dst: PeerId) -> String {
        format!("{}/view/grant/{dst}", self.prefix)
    }
    /// Virtual time, for observers: a copy of every Done `src` sends, dropped rather than waited
    /// for when an observer falls behind.
    pub fn view_done(&self, src: PeerId) -> String {
        format!("{}/view/done/{src}", self.prefix)
    }
    /// Virtual time, netem -> the recorder and observers: every live peer has stepped every
    /// instant before the one named (the progress), dropped rather than waited for.
    pub fn passed(&self) -> String {
        format!("{}/clock/passed", self.prefix)
    }
    /// Netem -> everyone: the run is over (virtual and wall time).
    pub fn end(&self) -> String {
        format!("{}/clock/end", self.prefix)
    }
    /// Wall time: netem announces the common start instant.
    pub fn start(&self) -> String {
        format!("{}/clock/start", self.prefix)
    }
    /// Liveliness token of a peer: `alive/<role>/<id>`, role one of operator, uav, netem.
    pub fn alive(&self, peer: PeerId) -> String {
        match peer {
            PeerId::Operator => format!("{}/alive/operator/operator", self.prefix),
            PeerId::Uav(_) => format!("{}/alive/uav/{peer}", self.prefix),
            PeerId::Netem => format!("{}/alive/netem/netem", self.prefix),
        }
    }
    /// Liveliness token of the recorder (`teleswarm run` itself), which netem can wait for so that
    /// no ground truth is published before someone listens.
    pub fn recorder_alive(&self) -> String {
        format!("{}/alive/recorder/recorder", self.prefix)
    }
    pub fn alive_all(&self) -> String {
        format!("{}/alive/**", self.prefix)
    }
    /// Netem's proxy for queries from `src` to `dst` (the topology negotiation): a query on this
    /// key crosses the emulated link src -> dst, its reply the link dst -> src.
    pub fn net(&self, src: PeerId, dst: PeerId) -> String {
        format!("{}/net/{src}/{dst}", self.prefix)
    }
    pub fn net_all(&self) -> String {
        format!("{}/net/*/*", self.prefix)
    }
    /// The queryable of peer `id` that netem forwards negotiation requests to.
    pub fn ctl_topology(&self, id: PeerId) -> String {
        format!("{}/ctl/{id}/topology", self.prefix)
    }
    /// Ground truth of a peer, for recorders; never impaired.
    pub fn obs(&self, peer: PeerId) -> String {
        format!("{}/obs/{peer}", self.prefix)
    }
    pub fn obs_all(&self) -> String {
        format!("{}/obs/*", self.prefix)
    }
    /// A live device -> the operator, wall time: the stylus target (`live_input.rs`).
    pub fn input_operator(&self) -> String {
        format!("{}/input/operator", self.prefix)
    }
    /// The operator -> a live device, wall time: the force f_m to feel (`live_input.rs`).
    pub fn feedback_operator(&self) -> String {
        format!("{}/feedback/operator", self.prefix)
    }

    /// Liveliness token of a peer that hands its files over to a recorder (`--hand-over`), from
    /// its start until the recorder has confirmed it holds them: `handover/alive/<host>/<peer>`.
    /// `host` is a key chunk naming where the peer runs (see [`Keys::host_chunk`]).
    pub fn handover_alive(&self, peer: PeerId, host: &str) -> String {
        format!("{}/handover/alive/{host}/{peer}", self.prefix)
    }
    pub fn handover_alive_all(&self) -> String {
        format!("{}/handover/alive/*/*", self.prefix)
    }
    /// Liveliness token of a peer whose files are complete and served on [`Keys::handover_files`].
    pub fn handover_ready(&self, peer: PeerId) -> String {
        format!("{}/handover/ready/{peer}", self.prefix)
    }
    pub fn handover_ready_all(&self) -> String {
        format!("{}/handover/ready/*", self.prefix)
    }
    /// Where a handing-over peer whose run failed says why, just before it stops: a recorder
    /// tells it from a peer that was lost.
    pub fn handover_failed(&self, peer: PeerId) -> String {
        format!("{}/handover/failed/{peer}", self.prefix)
    }
    pub fn handover_failed_all(&self) -> String {
        format!("{}/handover/failed/*", self.prefix)
    }
    /// The queryable of a peer's files: a query fetches them, one with `confirm=<sha256>`
    /// releases the peer (docs/wire.md, "Handing the files over").
    pub fn handover_files(&self, peer: PeerId) -> String {
        format!("{}/handover/files/{peer}", self.prefix)
    }
    /// A host name as one key chunk: every character outside letters, digits, `-`, `_` and `.`
    /// becomes `_`, at most 64 characters, `unknown` when nothing is left.
    pub fn host_chunk(host: &str) -> String {
        let clean: String = host
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' })
            .take(64)
            .collect();
        if clean.is_empty() { "unknown".to_string() } else { clean }
    }
    /// The host chunk of a [`Keys::handover_alive`] key.
    pub fn handover_host(key: &str) -> Option<&str> {
        key.rsplit('/').nth(1)
    }

    /// The peer named by the last chunk of a key (`.../tx/uav1/uav2` -> uav2, `.../done/uav3` -> uav3).
    pub fn last_peer(key: &str) -> Option<PeerId> {
        key.rsplit('/').next()?.parse().ok()
    }
    /// The peer named by the chunk before the last (`.../tx/uav1/uav2` -> uav1).
    pub fn second_last_peer(key: &str) -> Option<PeerId> {
        key.rsplit('/').nth(1)?.parse().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_their_peers() {
        let k = Keys::new("r1").unwrap();
        let tx = k.tx(PeerId::Uav(1), PeerId::Operator);
        assert_eq!(tx, "teleswarm/r1/tx/uav1/operator");
        assert_eq!(Keys::second_last_peer(&tx), Some(PeerId::Uav(1)));
        assert_eq!(Keys::last_peer(&tx), Some(PeerId::Operator));
        assert_eq!(k.alive(PeerId::Uav(3)), "teleswarm/r1/alive/uav/uav3");
        let net = k.net(PeerId::Uav(1), PeerId::Uav(4));
        assert_eq!(net, "teleswarm/r1/net/uav1/uav4");
        assert_eq!((Keys::second_last_peer(&net), Keys::last_peer(&net)), (Some(PeerId::Uav(1)), Some(PeerId::Uav(4))));
        assert_eq!(k.ctl_topology(PeerId::Uav(2)), "teleswarm/r1/ctl/uav2/topology");
        assert_eq!(k.input_operator(), "teleswarm/r1/input/operator");
        assert_eq!(k.feedback_operator(), "teleswarm/r1/feedback/operator");
        let alive = k.handover_alive(PeerId::Uav(4), &Keys::host_chunk("h3.lab/x*y"));
        assert_eq!(alive, "teleswarm/r1/handover/alive/h3.lab_x_y/uav4");
        assert_eq!((Keys::last_peer(&alive), Keys::handover_host(&alive)), (Some(PeerId::Uav(4)), Some("h3.lab_x_y")));
        assert_eq!(Keys::host_chunk(""), "unknown");
        assert_eq!(Keys::host_chunk(&"a".repeat(100)).len(), 64);
        assert_eq!(Keys::last_peer(&k.handover_files(PeerId::Netem)), Some(PeerId::Netem));
        assert!(Keys::new("a/b").is_err() && Keys::new("").is_err() && Keys::new("x*").is_err());
    }
}
