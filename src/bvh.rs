//! A bounding volume hierarchy over every primitive (spheres, polygons, triangles): binned SAH on
//! the host, flattened so that an interior node's children are adjacent (left, left + 1), and
//! packed for the GPU into inner nodes that carry their children's boxes quantized to 8 bits.

use crate::encode::types::{
    BvhNode, BVH_COUNT_L_SHIFT, BVH_COUNT_R_SHIFT, BVH_LEAF, BVH_LEAF_COUNT_SHIFT, BVH_LEAF_FIRST_MASK, BVH_LEFT_LEAF,
    BVH_MAX_LEAF, BVH_RIGHT_LEAF,
};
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

/// The binned surface-area split of `items` (`BINS` bins of their centroids' box `cbounds` per
/// axis): (cost, axis, position), None where no axis has extent or no split leaves both sides
/// non-empty.
fn best_split(items: &[u32], bounds: &[Bounds], centers: &[DVec3], cbounds: &Bounds) -> Option<(f64, usize, f64)> {
    let extent = cbounds.hi - cbounds.lo;
    let mut best: Option<(f64, usize, f64)> = None;
    for axis in 0..3 {
        if extent[axis].is_nan() || extent[axis] <= 0.0 {
            continue;
        }
        let mut bin_bounds = [Bounds::EMPTY; BINS];
        let mut bin_count = [0usize; BINS];
        let scale = BINS as f64 / extent[axis];
        let bin_of = |c: f64| (((c - cbounds.lo[axis]) * scale) as usize).min(BINS - 1);
        for &p in items {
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
    best
}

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
        let best = if n > MAX_LEAF { best_split(items, bounds, &centers, &cbounds) } else { None };
        // A leaf when small, when no split helps (cost of the leaf: n primitives over its area),
        // or when all centroids coincide.
        let leaf_cost = node_bounds.area() * n as f64;
        let split = match best {
            Some((cost, axis, pos)) if n > MAX_LEAF && (cost < leaf_cost || n > BVH_MAX_LEAF as usize) => Some((axis, pos)),
            _ if n > BVH_MAX_LEAF as usize => Some((extent.max_position(), cbounds.center()[extent.max_position()])),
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

/// The largest f32 not above `v`.
pub(crate) fn f32_down(v: f64) -> f32 {
    let f = v as f32;
    if f as f64 > v {
        f.next_down()
    } else {
        f
    }
}

/// The smallest f32 not below `v`.
pub(crate) fn f32_up(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) < v {
        f.next_up()
    } else {
        f
    }
}

/// The GPU form of `bvh`: its inner nodes in depth-first order, each with both children's
/// boxes and a leaf's primitive range in place of a leaf child, so a visit is two vec4 loads
/// (lavapipe loads storage one struct member per SIMD lane at a time: loads per visit set the
/// traversal's speed). The first inner child of a node is the next node, which leaves one
/// `first` field to say where the rest is (`child_links` decodes it). A root that is a leaf
/// becomes one node with that leaf and an empty one.
pub fn pack(bvh: &Bvh) -> Vec<BvhNode> {
    pack_at(bvh, 0, 0)
}

/// `pack` for nodes that will lie from `node_offset` in the node buffer and entries from
/// `prim_offset` in the entry buffer (a bottom level after the top one): `first` links moved.
pub fn pack_at(bvh: &Bvh, node_offset: u32, prim_offset: u32) -> Vec<BvhNode> {
    let Some(root) = bvh.nodes.first() else {
        return Vec::new();
    };
    if root.count > 0 {
        return vec![encode_node((root.bounds, Some(root.count)), (root.bounds, Some(0)), prim_offset + root.first)];
    }
    // Preorder with the left child popped first: a node's first inner child follows it.
    let mut gpu_ix = vec![u32::MAX; bvh.nodes.len()];
    let mut order = Vec::new();
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        gpu_ix[i] = order.len() as u32;
        order.push(i);
        let first = bvh.nodes[i].first as usize;
        for c in [first + 1, first] {
            if bvh.nodes[c].count == 0 {
                stack.push(c);
            }
        }
    }
    order
        .iter()
        .map(|&i| {
            let left = bvh.nodes[i].first as usize;
            let (l, r) = (bvh.nodes[left], bvh.nodes[left + 1]);
            let first = match (l.count > 0, r.count > 0) {
                (false, false) => node_offset + gpu_ix[left + 1],
                (false, true) => prim_offset + r.first,
                (true, _) => prim_offset + l.first,
            };
            let child = |n: Node| (n.bounds, (n.count > 0).then_some(n.count));
            encode_node(child(l), child(r), first)
        })
        .collect()
}

/// Twin of the link decode in `bvh_trace` (intersect.wgsl): the links of node `node_ix`'s
/// children, each an inner node's index or BVH_LEAF | count << BVH_LEAF_COUNT_SHIFT | first prim.
pub fn child_links(node_ix: u32, node: &BvhNode) -> [u32; 2] {
    let flags = node.frame[3];
    let first = node.q[3];
    let leaf = |count: u32, first: u32| BVH_LEAF | count << BVH_LEAF_COUNT_SHIFT | first;
    let count_l = (flags >> BVH_COUNT_L_SHIFT) & 7;
    let count_r = (flags >> BVH_COUNT_R_SHIFT) & 7;
    match (flags & BVH_LEFT_LEAF != 0, flags & BVH_RIGHT_LEAF != 0) {
        (false, false) => [node_ix + 1, first],
        (false, true) => [node_ix + 1, leaf(count_r, first)],
        (true, false) => [leaf(count_l, first), node_ix + 1],
        (true, true) => [leaf(count_l, first), leaf(count_r, first + count_l)],
    }
}

/// One node over children `l` and `r`, each a box and, for a leaf, its primitive count (boxes
/// first rounded outwards to f32, 8-bit planes). Per
/// axis the grid step 2^e is at least two f32 ulps of the node's largest coordinate and the
/// origin a multiple of it, so origin + q * 2^e is an f32 for every q in 0..=255 and the GPU's
/// dequantized planes are exact, FMA or not.
fn encode_node(l: (Bounds, Option<u32>), r: (Bounds, Option<u32>), first: u32) -> BvhNode {
    let round = |b: Bounds| (b.lo.to_array().map(|v| f32_down(v) as f64), b.hi.to_array().map(|v| f32_up(v) as f64));
    let ((l_lo, l_hi), (r_lo, r_hi)) = (round(l.0), round(r.0));
    let mut node = BvhNode { frame: [0; 4], q: [0, 0, 0, first & BVH_LEAF_FIRST_MASK] };
    for k in 0..3 {
        let (lo, hi) = (l_lo[k].min(r_lo[k]), l_hi[k].max(r_hi[k]));
        let mag = lo.abs().max(hi.abs());
        // ulp(mag) = 2^(exponent(mag) - 23); normal exponents only (-126 ..= 127).
        let e_min = if mag > 0.0 { mag.log2().floor() as i32 - 22 } else { -126 };
        let e_min = e_min.max(((hi - lo) / QUANT_MAX).log2().ceil() as i32).max(-126);
        let origin_of = |step: f64| (lo / step).floor() * step;
        // Bounded: the largest f32 exponent's grid covers any box the scene validation lets
        // through (positions within ±1e18); the search never runs past it.
        let e = (e_min..=127).find(|&e| hi - origin_of(2f64.powi(e)) <= QUANT_MAX * 2f64.powi(e)).unwrap_or(127);
        let step = 2f64.powi(e);
        let origin = origin_of(step);
        let q_lo = |v: f64| ((v - origin) / step).floor().clamp(0.0, QUANT_MAX) as u32;
        let q_hi = |v: f64| ((v - origin) / step).ceil().clamp(0.0, QUANT_MAX) as u32;
        node.frame[k] = (origin as f32).to_bits();
        node.frame[3] |= ((e + 127) as u32) << (8 * k);
        node.q[k] = q_lo(l_lo[k]) | q_hi(l_hi[k]) << 8 | q_lo(r_lo[k]) << 16 | q_hi(r_hi[k]) << 24;
    }
    if let Some(count) = l.1 {
        node.frame[3] |= BVH_LEFT_LEAF | count << BVH_COUNT_L_SHIFT;
    }
    if let Some(count) = r.1 {
        node.frame[3] |= BVH_RIGHT_LEAF | count << BVH_COUNT_R_SHIFT;
    }
    node
}

/// Grid steps per node extent (8-bit planes).
const QUANT_MAX: f64 = 255.0;

/// The f32 boxes the GPU decodes from `node` (twin of the decode in `bvh_trace`, intersect.wgsl):
/// ([lo_l, hi_l], [lo_r, hi_r]).
pub fn dequantize(node: &BvhNode) -> [[[f32; 3]; 2]; 2] {
    let plane = |k: usize, byte: u32| {
        let step = f32::from_bits(((node.frame[3] >> (8 * k)) & 255) << 23);
        f32::from_bits(node.frame[k]) + ((node.q[k] >> (8 * byte)) & 255) as f32 * step
    };
    [[0, 1], [2, 3]].map(|[lo, hi]| [std::array::from_fn(|k| plane(k, lo)), std::array::from_fn(|k| plane(k, hi))])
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
                assert!(node.count <= BVH_MAX_LEAF);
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

    /// Every child's box decodes (in f32, as the GPU does) to a box holding its f32 bounds, the
    /// decoded planes are exact, and the decoded links name the right nodes and leaves.
    #[test]
    fn packed_nodes_contain_their_children() {
        let mut bounds = Vec::new();
        for (i, (base, size)) in [(0.0, 0.3), (1e5, 1e-2), (-3e-6, 1e-9), (-7e4, 2e3), (0.0, 0.0)].into_iter().enumerate() {
            for j in 0..200 {
                let c =
                    DVec3::new(base + (j % 7) as f64 * size, base - (j / 7) as f64 * size * 0.7, (i * j) as f64 * size * 0.01);
                bounds.push(Bounds { lo: c - size * 0.5, hi: c + DVec3::new(size, 0.25 * size, 0.0) });
            }
        }
        let bvh = build(&bounds);
        let gpu = pack(&bvh);
        let mut stack = vec![(0usize, 0u32)];
        let mut leaves = 0;
        while let Some((tree_ix, gpu_ix)) = stack.pop() {
            let (node, g) = (bvh.nodes[tree_ix], &gpu[gpu_ix as usize]);
            let boxes = dequantize(g);
            for (c, link) in child_links(gpu_ix, g).into_iter().enumerate() {
                let child = bvh.nodes[node.first as usize + c];
                let [lo, hi] = boxes[c];
                for k in 0..3 {
                    assert!(
                        lo[k] <= f32_down(child.bounds.lo[k]) && hi[k] >= f32_up(child.bounds.hi[k]),
                        "node {tree_ix} child {c} axis {k}"
                    );
                    let step = 2f64.powi(((g.frame[3] >> (8 * k)) & 255) as i32 - 127);
                    let origin = f32::from_bits(g.frame[k]) as f64;
                    let plane = |byte: usize| origin + ((g.q[k] >> (8 * byte)) & 255) as f64 * step;
                    assert_eq!((lo[k] as f64, hi[k] as f64), (plane(2 * c), plane(2 * c + 1)));
                }
                if child.count > 0 {
                    leaves += 1;
                    assert_eq!(link & BVH_LEAF, BVH_LEAF);
                    assert_eq!(link & BVH_LEAF_FIRST_MASK, child.first);
                    assert_eq!((link >> BVH_LEAF_COUNT_SHIFT) & 15, child.count);
                } else {
                    assert_eq!(link & BVH_LEAF, 0);
                    stack.push((node.first as usize + c, link));
                }
            }
        }
        assert_eq!(leaves, bvh.nodes.iter().filter(|n| n.count > 0).count());
        assert_eq!(gpu.len(), bvh.nodes.len() - leaves);
    }

    #[test]
    fn a_leaf_root_packs_into_one_node_with_an_empty_second_leaf() {
        let bvh = build(&[Bounds { lo: DVec3::splat(-1.0), hi: DVec3::splat(2.5) }]);
        let gpu = pack(&bvh);
        assert_eq!(gpu.len(), 1);
        assert_eq!(child_links(0, &gpu[0]), [BVH_LEAF | 1 << BVH_LEAF_COUNT_SHIFT, BVH_LEAF | 1]);
        assert_eq!(dequantize(&gpu[0])[0], [[-1.0; 3], [2.5; 3]]);
    }

    #[test]
    fn coincident_centroids_still_terminate() {
        let b = Bounds { lo: DVec3::ZERO, hi: DVec3::ONE };
        let bvh = build(&vec![b; 100]);
        assert!(bvh.nodes.len() > 1 && bvh.depth < 20);
    }
}
