//! Near pairs of points without an O(n^2) pass: a k-d tree answering k-nearest-neighbour and
//! fixed-radius queries, O(n log n) to build and about O(log n + answer) per query on spread points.
//!
//! Distances are `(p - q).norm()` exactly as the greedy weighs its edges, so "all pairs within r"
//! means every pair whose edge weight is at most r: the boxes only prune, the test is on the weight.

use nalgebra::Vector3;
use std::collections::BinaryHeap;

/// Points per leaf: below this a linear scan is cheaper than splitting.
const LEAF: usize = 8;

/// A k-d tree over points given by index.
pub struct KdTree<'a> {
    points: &'a [Vector3<f64>],
    /// Point indices, permuted so that every node owns a contiguous range.
    order: Vec<usize>,
    nodes: Vec<Node>,
}

struct Node {
    /// The node's range of `order`.
    start: usize,
    end: usize,
    /// Bounding box of its points.
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Children (indices into `nodes`), `None` for a leaf.
    children: Option<(usize, usize)>,
}

impl<'a> KdTree<'a> {
    /// Builds the tree by median splits along the widest side of each box.
    pub fn new(points: &'a [Vector3<f64>]) -> Self {
        let mut tree = Self { points, order: (0..points.len()).collect(), nodes: Vec::new() };
        if !points.is_empty() {
            tree.build(0, points.len());
        }
        tree
    }

    fn build(&mut self, start: usize, end: usize) -> usize {
        let (lo, hi) = self.bounds(start, end);
        let id = self.nodes.len();
        self.nodes.push(Node { start, end, lo, hi, children: None });
        if end - start > LEAF {
            let axis = (hi - lo).imax();
            let mid = start + (end - start) / 2;
            let points = self.points;
            self.order[start..end]
                .select_nth_unstable_by(mid - start, |&a, &b| points[a][axis].total_cmp(&points[b][axis]));
            let left = self.build(start, mid);
            let right = self.build(mid, end);
            self.nodes[id].children = Some((left, right));
        }
        id
    }

    fn bounds(&self, start: usize, end: usize) -> (Vector3<f64>, Vector3<f64>) {
        let first = self.points[self.order[start]];
        self.order[start..end]
            .iter()
            .fold((first, first), |(lo, hi), &k| (lo.inf(&self.points[k]), hi.sup(&self.points[k])))
    }

    /// A lower bound of the distance from `p` to the box of `node`, a little below the exact one so
    /// that rounding never prunes a point at the radius.
    fn box_distance(&self, node: &Node, p: &Vector3<f64>) -> f64 {
        let gap = (node.lo - p).sup(&(p - node.hi)).sup(&Vector3::zeros());
        gap.norm() * (1.0 - 1e-12)
    }

    /// The `k` nearest other points of point `i`, nearest first, as `(distance, index)`; ties in
    /// distance by index. Fewer when there are fewer other points.
    pub fn nearest(&self, i: usize, k: usize) -> Vec<(f64, usize)> {
        // A max-heap of the best k so far, ordered by (distance, index).
        let mut best: BinaryHeap<(Dist, usize)> = BinaryHeap::with_capacity(k + 1);
        if k > 0 && !self.nodes.is_empty() {
            self.nearest_in(0, i, k, &mut best);
        }
        let mut out: Vec<(f64, usize)> = best.into_iter().map(|(d, j)| (d.0, j)).collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }

    fn nearest_in(&self, node: usize, i: usize, k: usize, best: &mut BinaryHeap<(Dist, usize)>) {
        let p = &self.points[i];
        let n = &self.nodes[node];
        if best.len() == k && self.box_distance(n, p) > best.peek().expect("k > 0").0.0 {
            return;
        }
        match n.children {
            None => {
                for &j in &self.order[n.start..n.end] {
                    if j == i {
                        continue;
                    }
                    let d = (p - self.points[j]).norm();
                    best.push((Dist(d), j));
                    if best.len() > k {
                        best.pop();
                    }
                }
            }
            Some((a, b)) => {
                // The nearer child first, so that the bound tightens early.
                let (da, db) = (self.box_distance(&self.nodes[a], p), self.box_distance(&self.nodes[b], p));
                let (first, second) = if da <= db { (a, b) } else { (b, a) };
                self.nearest_in(first, i, k, best);
                self.nearest_in(second, i, k, best);
            }
        }
    }

    /// Calls `f(j, distance)` for every other point `j` within `radius` of point `i`
    /// (`(p_i - p_j).norm() <= radius`), in no particular order.
    pub fn within(&self, i: usize, radius: f64, mut f: impl FnMut(usize, f64)) {
        if !self.nodes.is_empty() {
            self.within_in(0, i, radius, &mut f);
        }
    }

    fn within_in(&self, node: usize, i: usize, radius: f64, f: &mut impl FnMut(usize, f64)) {
        let p = &self.points[i];
        let n = &self.nodes[node];
        if self.box_distance(n, p) > radius {
            return;
        }
        match n.children {
            None => {
                for &j in &self.order[n.start..n.end] {
                    let d = (p - self.points[j]).norm();
                    if j != i && d <= radius {
                        f(j, d);
                    }
                }
            }
            Some((a, b)) => {
                self.within_in(a, i, radius, f);
                self.within_in(b, i, radius, f);
            }
        }
    }
}

/// A distance ordered by `total_cmp`, for the heap.
#[derive(Clone, Copy, PartialEq)]
struct Dist(f64);

impl Eq for Dist {}

impl PartialOrd for Dist {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Dist {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize) -> Vec<Vector3<f64>> {
        // A deterministic scatter with a far outlier and a coincident pair.
        let mut v: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let t = k as f64;
                Vector3::new((t * 0.7548).fract() * 10.0, (t * 0.5698).fract() * 10.0, (t * 0.3141).fract() * 10.0)
            })
            .collect();
        v.push(Vector3::new(1e4, -3.0, 2.0));
        v.push(v[3]);
        v
    }

    #[test]
    fn nearest_and_within_agree_with_brute_force() {
        let p = cloud(300);
        let tree = KdTree::new(&p);
        for i in [0, 3, 17, 150, p.len() - 2, p.len() - 1] {
            let mut all: Vec<(f64, usize)> =
                (0..p.len()).filter(|&j| j != i).map(|j| ((p[i] - p[j]).norm(), j)).collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            assert_eq!(tree.nearest(i, 7), all[..7].to_vec(), "point {i}");
            let r = all[20].0;
            let mut got = Vec::new();
            tree.within(i, r, |j, d| got.push((d, j)));
            got.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let want: Vec<(f64, usize)> = all.iter().copied().filter(|a| a.0 <= r).collect();
            assert_eq!(got, want, "point {i}");
        }
    }
}
