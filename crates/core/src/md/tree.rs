//! A complete 4-ary tournament tree over per-particle next-event times: O(log N) update, O(1) minimum.
//!
//! Why 4-ary: the four children of a node are 4 x 16 bytes, one aligned cache line, so replaying
//! a path reads one line per level and there are half as many levels as in a binary tree
//! (7 for N = 8000, 8 for N = 64000); the minimum of four keys is a short branch-light
//! sequence. Ties go to the lowest particle index, as in a binary tournament tree, so the
//! order of events is the same.

/// `(time, particle)` of a node: the earliest event of its subtree.
type Node = (f64, u32);

/// The four children of one node, aligned to a cache line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Group([Node; 4]);

/// Earliest of four sibling nodes (the first of equal keys: lowest index).
#[inline(always)]
fn min4(g: &[Node; 4]) -> Node {
    let a = if g[1].0 < g[0].0 { g[1] } else { g[0] };
    let b = if g[3].0 < g[2].0 { g[3] } else { g[2] };
    if b.0 < a.0 { b } else { a }
}

/// Group and entry of logical node `x` (stored at flat position `x + 3`).
#[inline(always)]
fn place(x: usize) -> (usize, usize) {
    let p = x + 3;
    (p / 4, p % 4)
}

/// Logical node `x` (root 0) has children `4x + 1 ..= 4x + 4`; node `x` is stored at flat
/// position `x + 3` (entry `(x + 3) % 4` of `group[(x + 3) / 4]`), so the children of `x`
/// fill exactly `group[x + 1]` and the root sits alone in `group[0]`. Leaves are the nodes of
/// the last level, `first + i` for particle `i`. Padding leaves (`i >= n`) keep an infinite
/// key, so they never win.
#[derive(Clone, Debug)]
pub struct EventTree {
    /// Logical index of the first leaf.
    first: usize,
    group: Vec<Group>,
}

impl EventTree {
    pub fn new(n: usize) -> Self {
        // 4^depth leaves, at least 4 (the root has a full group of children)
        let mut leaves = 4usize;
        while leaves < n {
            leaves *= 4;
        }
        let first = (leaves - 1) / 3;
        let nodes = first + leaves;
        let group = vec![Group([(f64::INFINITY, 0u32); 4]); nodes.div_ceil(4)];
        let mut t = EventTree { first, group };
        for i in 0..leaves {
            t.node_mut(first + i).1 = i as u32;
        }
        t.build();
        t
    }

    /// Earliest of node `x`'s four children (the first of equal keys: lowest index).
    #[inline(always)]
    fn winner(&self, x: usize) -> Node {
        min4(&self.group[x + 1].0)
    }

    #[inline(always)]
    fn node_mut(&mut self, x: usize) -> &mut Node {
        let (gi, ei) = place(x);
        &mut self.group[gi].0[ei]
    }

    /// Recomputes every internal node (after many keys changed at once).
    pub fn build(&mut self) {
        for x in (0..self.first).rev() {
            *self.node_mut(x) = self.winner(x);
        }
    }

    /// Sets the key of particle `i` without touching the tree (call [`EventTree::build`] after).
    #[inline(always)]
    pub fn set_key(&mut self, i: usize, k: f64) {
        let x = self.first + i;
        self.node_mut(x).0 = k;
    }

    /// Sets the key of particle `i` and replays its path towards the root, stopping where a
    /// node comes out unchanged (then so do all above it).
    #[inline(always)]
    pub fn update(&mut self, i: usize, k: f64) {
        let mut x = self.first + i;
        let mut cur: Node = (k, i as u32);
        // node x sits in group (x + 3) / 4 at entry (x + 3) % 4, and that group holds the
        // children of its parent (x - 1) / 4: writing a node and taking the minimum of its
        // group gives the parent, one group per level
        loop {
            let (gi, ei) = place(x);
            let g = &mut self.group[gi].0;
            let e = &mut g[ei];
            if e.1 == cur.1 && e.0.to_bits() == cur.0.to_bits() {
                return;
            }
            *e = cur;
            if x == 0 {
                return;
            }
            cur = min4(g);
            x = (x - 1) / 4;
        }
    }

    /// As [`EventTree::update`] for the particle at the top: every node on its path held it,
    /// so nearly every node changes and the test for an early stop seldom pays.
    #[inline(always)]
    pub fn update_top(&mut self, i: usize, k: f64) {
        let mut x = self.first + i;
        let mut cur: Node = (k, i as u32);
        while x > 0 {
            let (gi, ei) = place(x);
            let g = &mut self.group[gi].0;
            g[ei] = cur;
            cur = min4(g);
            x = (x - 1) / 4;
        }
        self.group[0].0[3] = cur;
    }

    /// Starts loading the groups on particle `i`'s path (before an update of `i`).
    #[inline(always)]
    pub fn prefetch_path(&self, i: usize) {
        let mut x = self.first + i;
        while x > 0 {
            super::mem::prefetch(&self.group[place(x).0]);
            x = (x - 1) / 4;
        }
    }

    /// The particle with the earliest event, and its time.
    #[inline(always)]
    pub fn top(&self) -> (usize, f64) {
        let (t, i) = self.group[0].0[3];
        (i as usize, t)
    }
}

#[cfg(test)]
mod tests {
    use super::EventTree;

    /// The tree always reports the earliest key, ties to the lowest index.
    #[test]
    fn tracks_the_minimum() {
        for n in [2usize, 3, 5, 17, 100] {
            let mut t = EventTree::new(n);
            let mut keys = vec![f64::INFINITY; n];
            let mut s = 12345u64;
            for step in 0..2000 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let i = (s >> 33) as usize % n;
                let k = ((s >> 40) % 50) as f64;
                if step % 3 == 0 {
                    // the top's own update, as after its event
                    let (top, _) = t.top();
                    keys[top] = k;
                    t.update_top(top, k);
                } else if step % 97 == 0 {
                    keys[i] = k;
                    for (j, &kj) in keys.iter().enumerate() {
                        t.set_key(j, kj);
                    }
                    t.build();
                } else {
                    keys[i] = k;
                    t.update(i, k);
                }
                let best = (0..n).fold(0, |b, j| if keys[j] < keys[b] { j } else { b });
                assert_eq!(t.top(), (best, keys[best]), "n = {n}, step {step}");
            }
        }
    }
}
