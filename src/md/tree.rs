//! A complete binary (tournament) tree over per-particle next-event times: O(log N) update, O(1) minimum.

/// Node `k` holds the earliest `(time, particle)` of its subtree; leaves sit at `p + i`.
/// Keys live in the nodes, so replaying a path reads one cache line per level. Padding leaves
/// (`i >= n`) keep an infinite key, so they never win.
#[derive(Clone, Debug)]
pub struct EventTree {
    p: usize,
    node: Vec<(f64, u32)>,
}

impl EventTree {
    pub fn new(n: usize) -> Self {
        let p = n.next_power_of_two().max(2);
        let mut node = vec![(f64::INFINITY, 0u32); 2 * p];
        for i in 0..p {
            node[p + i].1 = i as u32;
        }
        let mut t = EventTree { p, node };
        t.build();
        t
    }

    /// Recomputes every internal node (after many keys changed at once).
    pub fn build(&mut self) {
        for x in (1..self.p).rev() {
            self.node[x] = self.winner(x);
        }
    }

    #[inline(always)]
    fn winner(&self, x: usize) -> (f64, u32) {
        let (a, b) = (self.node[2 * x], self.node[2 * x + 1]);
        if a.0 <= b.0 { a } else { b }
    }

    /// Sets the key of particle `i` without touching the tree (call [`EventTree::build`] after).
    #[inline(always)]
    pub fn set_key(&mut self, i: usize, k: f64) {
        self.node[self.p + i].0 = k;
    }

    /// Sets the key of particle `i` and replays its path to the root.
    #[inline(always)]
    pub fn update(&mut self, i: usize, k: f64) {
        let mut x = self.p + i;
        self.node[x].0 = k;
        x >>= 1;
        while x > 0 {
            self.node[x] = self.winner(x);
            x >>= 1;
        }
    }

    /// The particle with the earliest event, and its time.
    #[inline(always)]
    pub fn top(&self) -> (usize, f64) {
        let (t, i) = self.node[1];
        (i as usize, t)
    }
}
