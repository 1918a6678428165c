//! A bounding volume hierarchy over every primitive (spheres, polygons, triangles): binned SAH on
//! the host, flattened so that an interior node's children are adjacent (left, left + 1).

use glam::DVec3;

/// A primitive's bounds, in camera-relative f64.
#[derive(Debug, Clone, Copy)]
pub struct Bounds {
    pub lo: DVec3,
    pub hi: DVec3,
}

impl Bounds {
    pub const EMPTY: Bounds = Bounds { lo: DVec3::INFINITY, hi: DVec3::NEG_INFINITY };

    pub fn union(self, o: Bounds) -> Bounds {
        Bounds { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    pub fn grow(self, p: DVec3) -> Bounds {
        Bounds { lo: self.lo.min(p), hi: self.hi.max(p) }
    }

    fn area(self) -> f64 {
        let d = (self.hi - self.lo).max(DVec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }

    fn center(self) -> DVec3 {
        0.5 * (self.lo + self.hi)
    }
}

/// A flattened node: a leaf when `count > 0` (primitives `prims[first..first + count]`), else an
/// interior node whose children are `first` and `first + 1`.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub bounds: Bounds,
    pub first: u32,
    pub count: u32,
}

#[derive(Debug, Clone, Default)]
pub struct Bvh {
    pub nodes: Vec<Node>,
    /// Primitive indices (prim_ix) in leaf order.
    pub prims: Vec<u32>,
    pub depth: u32,
}

const BINS: usize = 12;
const MAX_LEAF: usize = 4;

/// Builds the hierarchy with binned SAH (12 bins per axis over centroid bounds).
pub fn build(bounds: &[Bounds]) -> Bvh {
    let mut bvh = Bvh { nodes: Vec::new(), prims: (0..bounds.len() as u32).collect(), depth: 0 };
    if bounds.is_empty() {
        return bvh;
    }
    let centers: Vec<DVec3> = bounds.iter().map(|b| b.center()).collect();
    bvh.nodes.push(Node { bounds: Bounds::EMPTY, first: 0, count: 0 });
    // (node index, prims range, depth)
    let mut work = vec![(0usize, 0usize, bounds.len(), 1u32)];
    while let Some((node_ix, start, end, depth)) = work.pop() {
        bvh.depth = bvh.depth.max(depth);
        let items = &mut bvh.prims[start..end];
        let node_bounds = items.iter().fold(Bounds::EMPTY, |b, &p| b.union(bounds[p as usize]));
        let cbounds = items.iter().fold(Bounds::EMPTY, |b, &p| b.grow(centers[p as usize]));
        bvh.nodes[node_ix].bounds = node_bounds;
        let n = items.len();
        let extent = cbounds.hi - cbounds.lo;
        let mut best: Option<(f64, usize, f64)> = None; // (cost, axis, split position)
        if n > MAX_LEAF {
            for axis in 0..3 {
                if extent[axis].is_nan() || extent[axis] <= 0.0 {
                    continue;
                }
                let mut bin_bounds = [Bounds::EMPTY; BINS];
                let mut bin_count = [0usize; BINS];
                let scale = BINS as f64 / extent[axis];
                let bin_of = |c: f64| (((c - cbounds.lo[axis]) * scale) as usize).min(BINS - 1);
                for &p in items.iter() {
                    let b = bin_of(centers[p as usize][axis]);
                    bin_count[b] += 1;
                    bin_bounds[b] = bin_bounds[b].union(bounds[p as usize]);
                }
                let mut right_area = [0.0; BINS];
                let mut right_count = [0usize; BINS];
                let (mut acc, mut cnt) = (Bounds::EMPTY, 0);
                for i in (1..BINS).rev() {
                    acc = acc.union(bin_bounds[i]);
                    cnt += bin_count[i];
                    right_area[i] = acc.area();
                    right_count[i] = cnt;
                }
                let (mut acc, mut cnt) = (Bounds::EMPTY, 0);
                for i in 0..BINS - 1 {
                    acc = acc.union(bin_bounds[i]);
                    cnt += bin_count[i];
                    if cnt == 0 || right_count[i + 1] == 0 {
                        continue;
                    }
                    let cost = acc.area() * cnt as f64 + right_area[i + 1] * right_count[i + 1] as f64;
                    if best.is_none_or(|b| cost < b.0) {
                        best = Some((cost, axis, cbounds.lo[axis] + (i + 1) as f64 / scale));
                    }
                }
            }
        }
        // A leaf when small, when no split helps (cost of the leaf: n primitives over its area),
        // or when all centroids coincide.
        let leaf_cost = node_bounds.area() * n as f64;
        let split = match best {
            Some((cost, axis, pos)) if n > MAX_LEAF && (cost < leaf_cost || n > 16) => Some((axis, pos)),
            _ if n > 16 => Some((extent.max_position(), cbounds.center()[extent.max_position()])),
            _ => None,
        };
        let Some((axis, pos)) = split else {
            bvh.nodes[node_ix].first = start as u32;
            bvh.nodes[node_ix].count = n as u32;
            continue;
        };
        // Partition around the split; fall back to the median if one side came out empty.
        let mut mid = partition_in_place(items, |p| centers[*p as usize][axis] < pos);
        if mid == 0 || mid == n {
            items.sort_by(|a, b| centers[*a as usize][axis].total_cmp(&centers[*b as usize][axis]));
            mid = n / 2;
        }
        let left = bvh.nodes.len();
        bvh.nodes.push(Node { bounds: Bounds::EMPTY, first: 0, count: 0 });
        bvh.nodes.push(Node { bounds: Bounds::EMPTY, first: 0, count: 0 });
        bvh.nodes[node_ix].first = left as u32;
        work.push((left + 1, start + mid, end, depth + 1));
        work.push((left, start, start + mid, depth + 1));
    }
    bvh
}

/// Moves the items satisfying `pred` to the front; returns how many there are.
fn partition_in_place<T>(items: &mut [T], pred: impl Fn(&T) -> bool) -> usize {
    let mut i = 0;
    for j in 0..items.len() {
        if pred(&items[j]) {
            items.swap(i, j);
            i += 1;
        }
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_primitive_in_exactly_one_leaf_inside_its_node() {
        let bounds: Vec<Bounds> = (0..1000)
            .map(|i| {
                let c = DVec3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64 * 0.5);
                Bounds { lo: c - 0.2, hi: c + 0.2 }
            })
            .collect();
        let bvh = build(&bounds);
        let mut seen = vec![0; bounds.len()];
        let mut stack = vec![(0usize, Bounds { lo: DVec3::splat(-1e9), hi: DVec3::splat(1e9) })];
        while let Some((ix, parent)) = stack.pop() {
            let node = bvh.nodes[ix];
            assert!(node.bounds.lo.cmpge(parent.lo).all() && node.bounds.hi.cmple(parent.hi).all());
            if node.count > 0 {
                assert!(node.count as usize <= 16);
                for &p in &bvh.prims[node.first as usize..(node.first + node.count) as usize] {
                    seen[p as usize] += 1;
                    let b = bounds[p as usize];
                    assert!(b.lo.cmpge(node.bounds.lo).all() && b.hi.cmple(node.bounds.hi).all());
                }
            } else {
                stack.push((node.first as usize, node.bounds));
                stack.push((node.first as usize + 1, node.bounds));
            }
        }
        assert!(seen.iter().all(|s| *s == 1));
        assert!(bvh.depth < 30, "depth {}", bvh.depth);
    }

    #[test]
    fn coincident_centroids_still_terminate() {
        let b = Bounds { lo: DVec3::ZERO, hi: DVec3::ONE };
        let bvh = build(&vec![b; 100]);
        assert!(bvh.nodes.len() > 1 && bvh.depth < 20);
    }
}
