//! The one error type of the topology algorithms.

use std::fmt;

/// Why the complete graph on the UAVs is not infinitesimally rigid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Degeneracy {
    /// Some UAVs share a position and too few distinct positions remain to span the space a rigid
    /// framework needs; each group lists the ids at one position.
    Coincident { groups: Vec<Vec<u16>> },
    /// All UAVs lie on one line.
    Collinear,
    /// All UAVs (n >= 4) lie in one plane.
    Coplanar,
    /// No simple geometric cause: the numerical rank of the complete graph is too low.
    Rank { rank: usize, required: usize },
}

impl fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Degeneracy::Coincident { groups } => {
                write!(f, "coincident UAVs")?;
                for (k, g) in groups.iter().enumerate() {
                    let ids: Vec<String> = g.iter().map(|id| format!("uav{id}")).collect();
                    write!(f, "{} {}", if k == 0 { "" } else { ";" }, ids.join(", "))?;
                }
                Ok(())
            }
            Degeneracy::Collinear => write!(f, "all UAVs are collinear"),
            Degeneracy::Coplanar => write!(f, "all UAVs are coplanar"),
            Degeneracy::Rank { rank, required } => write!(f, "rank {rank} < {required}"),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopologyError {
    #[error("a rigid graph needs at least 2 UAVs, got {0}")]
    TooFewUavs(usize),
    #[error("uav{0} appears more than once")]
    DuplicateId(u16),
    #[error("uav{0} has a non-finite position")]
    NonFinitePosition(u16),
    /// Coordinates beyond [`super::MAX_COORDINATE_M`], or a spread under [`super::MIN_SPREAD_M`].
    #[error(
        "positions too large or too small to compare: {what}; coordinates must be at most 1e50 m in magnitude \
         and the UAVs must span at least 1e-50 m (or coincide exactly)"
    )]
    OutOfScale { what: String },
    /// The configuration itself admits no rigid graph: even the complete graph is flexible.
    #[error("degenerate configuration, the complete graph is not rigid: {0}")]
    Degenerate(Degeneracy),
    /// The configuration is fine but the links the caller allows cannot make it rigid.
    #[error(
        "the usable edges leave the framework flexible: rank {rank} of required {required}{}",
        under_constrained_note(.under_constrained)
    )]
    Flexible { rank: usize, required: usize, under_constrained: Vec<u16> },
    /// [`super::min_weight_rigid_graph_large`]: its candidate edges leave the framework flexible, and
    /// every usable pair is too many to try ([`super::large_swarm::ALL_PAIRS_BUDGET`]).
    #[error(
        "the candidate edges (the {nearest} nearest of every UAV) leave the framework flexible: rank {rank} of \
         required {required}; the {pairs} pairs within the range are more than the {budget} a large swarm tries"
    )]
    FlexibleAmongCandidates { rank: usize, required: usize, nearest: usize, pairs: usize, budget: usize },
    #[error("the leader uav{0} is not a vertex of the graph")]
    UnknownLeader(u16),
    #[error("edge uav{0}-uav{1} is not between two distinct vertices of the graph")]
    BadEdge(u16, u16),
    /// Hakimi's condition fails: no orientation gives every vertex its out-degree.
    #[error("no orientation with out-degrees 0, 1, 2, 3, ...: {oriented} of {edges} edges placed")]
    NoOrientation { oriented: usize, edges: usize },
}

fn under_constrained_note(ids: &[u16]) -> String {
    if ids.is_empty() {
        String::new()
    } else {
        let ids: Vec<String> = ids.iter().map(|id| format!("uav{id}")).collect();
        format!("; too few usable links at {}", ids.join(", "))
    }
}
