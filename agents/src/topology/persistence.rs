//! Orienting a minimally rigid graph into a minimally persistent one (Lemma 4 as corrected in ERRATA).
//!
//! An arc `i -> j` means **i listens to j**: j is an out-neighbour of i, j transmits its state to i and i
//! keeps its distance to j. In 3D a minimally rigid graph is persistent iff every out-degree is at most 3
//! (Yu, Hendrickx, Fidan, Anderson, Blondel, Automatica 2007). The out-degrees used here are: the leader
//! 0 (it hears nobody, only the operator), the first follower 1, the second follower 2, every other
//! vertex 3; they sum to 3n - 6 = |E|, so every vertex gets exactly its capacity.
//!
//! # How the followers are chosen, and acyclicity
//!
//! An acyclic orientation with these out-degrees is exactly an ordering leader, f1, f2, v4, v5, ... in
//! which every vertex has as many earlier neighbours as its out-degree, and listens to them (a vertex
//! addition, Henneberg 0-extension, sequence rooted at the leader). It is found by peeling in reverse:
//! while more than three vertices remain, remove a non-leader vertex with at most 3 remaining neighbours,
//! which then listens to those neighbours. Among the candidates the one **farthest from the leader**
//! (shortest-path length along the graph's edges, ties: higher id first) goes first, so distant UAVs
//! listen to nearer ones. In a (3,6)-tight graph every vertex of a remaining tight subgraph has at least
//! 3 neighbours in it, so removing one never strands another; and the vertices that can never be peeled
//! (those in a subgraph where every non-leader has 4 or more neighbours) are the same whatever the
//! order, like a k-core. So if the peeling reaches three vertices the orientation is acyclic, and if it
//! does not, no acyclic orientation with these out-degrees exists: nobody in the stuck core would
//! listen to the last core vertex of a topological order, so all its core edges would be out-edges,
//! more than 3. The last two non-leader vertices, nearest the leader first, are the first and second
//! followers.
//!
//! When the peeling stops early (for example on an octahedron or an icosahedron, where every degree is
//! 4 or 5), f1 and f2 are the two remaining vertices nearest the leader and the remaining edges are
//! oriented exactly by Hakimi's theorem as a bipartite flow ([`hakimi_orientation`]): each edge sends
//! one unit to one of its endpoints, vertex v accepts at most cap(v). In a (3,6)-sparse graph any choice
//! of distinct f1 and f2 is feasible (every subset S has |E(S)| <= 3|S| - 6 <= cap(S)); infeasibility,
//! possible only for a graph that is not minimally rigid, is an error. `acyclic` is then checked on the
//! result rather than assumed.

use super::error::TopologyError;
use super::rigid_graph::RigidGraph;
use std::collections::{BTreeMap, VecDeque};

/// A minimally persistent orientation of a rigid graph.
#[derive(Debug, Clone, PartialEq)]
pub struct PersistentGraph {
    pub leader: u16,
    /// Out-degree 1 (absent for a single UAV).
    pub first_follower: Option<u16>,
    /// Out-degree 2 (absent for fewer than three UAVs).
    pub second_follower: Option<u16>,
    /// For every vertex, the vertices it listens to, ascending (empty for the leader).
    pub out_neighbours: BTreeMap<u16, Vec<u16>>,
    /// For every vertex, how many vertices it listens to.
    pub out_degree: BTreeMap<u16, usize>,
    /// Whether the directed graph has no cycle (information flows down from the leader only).
    pub acyclic: bool,
}

impl PersistentGraph {
    /// All arcs `(listener, source)`: `listener` hears `source`.
    pub fn arcs(&self) -> Vec<(u16, u16)> {
        self.out_neighbours.iter().flat_map(|(&i, js)| js.iter().map(move |&j| (i, j))).collect()
    }

    /// The vertices that listen to `id`, ascending: the UAVs `id` must transmit to.
    pub fn listeners(&self, id: u16) -> Vec<u16> {
        self.out_neighbours.iter().filter(|(_, js)| js.contains(&id)).map(|(&i, _)| i).collect()
    }
}

/// The out-degree capacity of the leader, the first, the second and every other follower.
pub const CAPACITY: [usize; 4] = [0, 1, 2, 3];

/// Orients `graph` with `leader` at out-degree 0 (see the module documentation for the rule).
pub fn orient(graph: &RigidGraph, leader: u16) -> Result<PersistentGraph, TopologyError> {
    let vertices = &graph.vertices;
    let n = vertices.len();
    let index = |id: u16| vertices.binary_search(&id).ok();
    let l = index(leader).ok_or(TopologyError::UnknownLeader(leader))?;
    let mut edges = Vec::with_capacity(graph.edges.len());
    for &(a, b, w) in &graph.edges {
        match (index(a), index(b)) {
            (Some(i), Some(j)) if i != j => edges.push((i, j, w)),
            _ => return Err(TopologyError::BadEdge(a, b)),
        }
    }
    let mut incident: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (k, &(i, j, _)) in edges.iter().enumerate() {
        incident[i].push(k);
        incident[j].push(k);
    }
    let dist = shortest_paths(n, &edges, &incident, l);
    // Farther first; among equals the higher id (vertices are sorted by id, so the higher index).
    let farther = |a: usize, b: usize| dist[a].total_cmp(&dist[b]).then(a.cmp(&b));

    // tail[k]: the endpoint that gets edge k as an out-edge (the listener).
    let mut tail: Vec<Option<usize>> = vec![None; edges.len()];
    let mut alive = vec![true; n];
    let mut degree: Vec<usize> = incident.iter().map(Vec::len).collect();
    let mut remaining = n;
    while remaining > 3 {
        let Some(v) = (0..n).filter(|&v| alive[v] && v != l && degree[v] <= 3).max_by(|&a, &b| farther(a, b)) else {
            break;
        };
        alive[v] = false;
        remaining -= 1;
        for &k in &incident[v] {
            if tail[k].is_none() {
                tail[k] = Some(v);
                let (i, j, _) = edges[k];
                degree[if i == v { j } else { i }] -= 1;
            }
        }
    }

    // The followers: the remaining non-leader vertices nearest the leader.
    let mut core: Vec<usize> = (0..n).filter(|&v| alive[v] && v != l).collect();
    core.sort_by(|&a, &b| farther(a, b));
    let f1 = core.first().copied();
    let f2 = core.get(1).copied();
    let mut cap = vec![CAPACITY[3]; n];
    cap[l] = CAPACITY[0];
    if let Some(f) = f1 {
        cap[f] = CAPACITY[1];
    }
    if let Some(f) = f2 {
        cap[f] = CAPACITY[2];
    }

    // The edges left among the remaining vertices are oriented exactly by max-flow.
    let open: Vec<usize> = (0..edges.len()).filter(|&k| tail[k].is_none()).collect();
    let open_pairs: Vec<(usize, usize)> = open.iter().map(|&k| (edges[k].0, edges[k].1)).collect();
    let open_cap: Vec<usize> = (0..n).map(|v| if alive[v] { cap[v] } else { 0 }).collect();
    match hakimi_orientation(n, &open_pairs, &open_cap) {
        Ok(t) => {
            for (&k, t) in open.iter().zip(t) {
                tail[k] = Some(t);
            }
        }
        Err(placed) => {
            return Err(TopologyError::NoOrientation {
                oriented: edges.len() - open.len() + placed,
                edges: edges.len(),
            });
        }
    }

    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (k, &(i, j, _)) in edges.iter().enumerate() {
        let t = tail[k].expect("every edge is oriented");
        out[t].push(if t == i { j } else { i });
    }
    for (v, o) in out.iter().enumerate() {
        if o.len() > cap[v] {
            return Err(TopologyError::NoOrientation { oriented: edges.len(), edges: edges.len() });
        }
    }
    let acyclic = is_acyclic(n, &out);
    let out_neighbours: BTreeMap<u16, Vec<u16>> = out
        .iter()
        .enumerate()
        .map(|(v, o)| {
            let mut ids: Vec<u16> = o.iter().map(|&u| vertices[u]).collect();
            ids.sort_unstable();
            (vertices[v], ids)
        })
        .collect();
    let out_degree = out_neighbours.iter().map(|(&v, o)| (v, o.len())).collect();
    Ok(PersistentGraph {
        leader,
        first_follower: f1.map(|v| vertices[v]),
        second_follower: f2.map(|v| vertices[v]),
        out_neighbours,
        out_degree,
        acyclic,
    })
}

/// Dijkstra from `source` along edge lengths; unreachable vertices are at infinity. O(n^2), n is small.
fn shortest_paths(n: usize, edges: &[(usize, usize, f64)], incident: &[Vec<usize>], source: usize) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[source] = 0.0;
    for _ in 0..n {
        let Some(u) = (0..n).filter(|&v| !done[v] && dist[v].is_finite()).min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        else {
            break;
        };
        done[u] = true;
        for &k in &incident[u] {
            let (i, j, w) = edges[k];
            let v = if i == u { j } else { i };
            if dist[u] + w < dist[v] {
                dist[v] = dist[u] + w;
            }
        }
    }
    dist
}

/// Kahn's algorithm on `out` (arcs v -> out[v]).
fn is_acyclic(n: usize, out: &[Vec<usize>]) -> bool {
    let mut indeg = vec![0usize; n];
    for o in out {
        for &u in o {
            indeg[u] += 1;
        }
    }
    let mut queue: VecDeque<usize> = (0..n).filter(|&v| indeg[v] == 0).collect();
    let mut seen = 0;
    while let Some(v) = queue.pop_front() {
        seen += 1;
        for &u in &out[v] {
            indeg[u] -= 1;
            if indeg[u] == 0 {
                queue.push_back(u);
            }
        }
    }
    seen == n
}

/// Hakimi's orientation as a maximum flow: orient every edge `(i, j)` out of one of its endpoints so
/// that vertex v has out-degree at most `capacity[v]`. Returns, for each edge, the endpoint it leaves
/// (the listener), or `Err(placed)` with the size of a maximum partial orientation when none exists.
///
/// Network: source -> edge node (1) -> each endpoint (1) -> sink (capacity[v]); Dinic's algorithm,
/// O(E^1.5) on this unit-capacity bipartite network. Deterministic: the same input gives the same answer.
pub fn hakimi_orientation(n: usize, edges: &[(usize, usize)], capacity: &[usize]) -> Result<Vec<usize>, usize> {
    assert_eq!(capacity.len(), n, "one capacity per vertex");
    let m = edges.len();
    let (source, sink) = (0, 1 + m + n);
    let edge_node = |k: usize| 1 + k;
    let vertex_node = |v: usize| 1 + m + v;
    let mut net = Dinic::new(2 + m + n);
    let mut choice = Vec::with_capacity(m);
    for (k, &(i, j)) in edges.iter().enumerate() {
        assert!(i < n && j < n && i != j, "edge ({i}, {j}) is not between two of {n} vertices");
        net.add(source, edge_node(k), 1);
        let to_i = net.add(edge_node(k), vertex_node(i), 1);
        let to_j = net.add(edge_node(k), vertex_node(j), 1);
        choice.push((to_i, to_j));
    }
    for (v, &c) in capacity.iter().enumerate() {
        if c > 0 {
            net.add(vertex_node(v), sink, c);
        }
    }
    let flow = net.max_flow(source, sink);
    if flow < m {
        return Err(flow);
    }
    Ok(edges.iter().zip(&choice).map(|(&(i, j), &(to_i, _))| if net.arcs[to_i].cap == 0 { i } else { j }).collect())
}

#[derive(Debug, Clone, Copy)]
struct Arc {
    to: usize,
    cap: usize,
}

/// A small Dinic max-flow; arcs are stored in pairs (forward at 2k, residual at 2k + 1).
struct Dinic {
    arcs: Vec<Arc>,
    adj: Vec<Vec<usize>>,
    level: Vec<i64>,
    next: Vec<usize>,
}

impl Dinic {
    fn new(nodes: usize) -> Self {
        Self { arcs: Vec::new(), adj: vec![Vec::new(); nodes], level: vec![-1; nodes], next: vec![0; nodes] }
    }

    /// Adds `from -> to` with capacity `cap`; returns the forward arc's index.
    fn add(&mut self, from: usize, to: usize, cap: usize) -> usize {
        let k = self.arcs.len();
        self.arcs.push(Arc { to, cap });
        self.arcs.push(Arc { to: from, cap: 0 });
        self.adj[from].push(k);
        self.adj[to].push(k + 1);
        k
    }

    fn bfs(&mut self, s: usize, t: usize) -> bool {
        self.level.iter_mut().for_each(|l| *l = -1);
        self.level[s] = 0;
        let mut queue = VecDeque::from([s]);
        while let Some(u) = queue.pop_front() {
            for &a in &self.adj[u] {
                let Arc { to, cap } = self.arcs[a];
                if cap > 0 && self.level[to] < 0 {
                    self.level[to] = self.level[u] + 1;
                    queue.push_back(to);
                }
            }
        }
        self.level[t] >= 0
    }

    /// One augmenting path in the level graph (iterative, so deep networks cannot overflow the stack).
    fn augment(&mut self, s: usize, t: usize) -> usize {
        let mut path: Vec<usize> = Vec::new();
        let mut u = s;
        loop {
            if u == t {
                let f = path.iter().map(|&a| self.arcs[a].cap).min().unwrap_or(0);
                for &a in &path {
                    self.arcs[a].cap -= f;
                    self.arcs[a ^ 1].cap += f;
                }
                return f;
            }
            let mut advanced = false;
            while self.next[u] < self.adj[u].len() {
                let a = self.adj[u][self.next[u]];
                let Arc { to, cap } = self.arcs[a];
                if cap > 0 && self.level[to] == self.level[u] + 1 {
                    path.push(a);
                    u = to;
                    advanced = true;
                    break;
                }
                self.next[u] += 1;
            }
            if !advanced {
                // Dead end: never try u again in this phase, step back.
                self.level[u] = -1;
                match path.pop() {
                    Some(a) => {
                        u = self.arcs[a ^ 1].to;
                        self.next[u] += 1;
                    }
                    None => return 0,
                }
            }
        }
    }

    fn max_flow(&mut self, s: usize, t: usize) -> usize {
        let mut flow = 0;
        while self.bfs(s, t) {
            self.next.iter_mut().for_each(|x| *x = 0);
            loop {
                let f = self.augment(s, t);
                if f == 0 {
                    break;
                }
                flow += f;
            }
        }
        flow
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hakimi_respects_capacities_and_reports_infeasible() {
        // A triangle with capacities 0, 1, 2 has exactly one orientation.
        let tails = hakimi_orientation(3, &[(0, 1), (0, 2), (1, 2)], &[0, 1, 2]).unwrap();
        assert_eq!(tails, vec![1, 2, 2]);
        // K4 (6 edges) cannot fit capacities summing to 5.
        let k4 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
        assert_eq!(hakimi_orientation(4, &k4, &[0, 1, 2, 2]), Err(5));
    }
}
