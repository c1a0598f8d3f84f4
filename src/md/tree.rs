//! A complete binary (tournament) tree over per-particle next-event times: O(log N) update, O(1) minimum.

/// Node `k` holds the particle with the earliest key in its subtree; leaves sit at `p + i`.
/// Padding leaves (`i >= n`) keep an infinite key, so they never win.
#[derive(Clone, Debug)]
pub struct EventTree {
    p: usize,
    node: Vec<u32>,
    key: Vec<f64>,
}

impl EventTree {
    pub fn new(n: usize) -> Self {
        let p = n.next_power_of_two().max(2);
        let mut node = vec![0u32; 2 * p];
        for i in 0..p {
            node[p + i] = i as u32;
        }
        let mut t = EventTree { p, node, key: vec![f64::INFINITY; p] };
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
    fn winner(&self, x: usize) -> u32 {
        let (a, b) = (self.node[2 * x], self.node[2 * x + 1]);
        if self.key[a as usize] <= self.key[b as usize] { a } else { b }
    }

    /// Sets the key of particle `i` without touching the tree (call [`EventTree::build`] after).
    #[inline(always)]
    pub fn set_key(&mut self, i: usize, k: f64) {
        self.key[i] = k;
    }

    /// Sets the key of particle `i` and replays its path to the root.
    #[inline(always)]
    pub fn update(&mut self, i: usize, k: f64) {
        self.key[i] = k;
        let mut x = (self.p + i) >> 1;
        while x > 0 {
            self.node[x] = self.winner(x);
            x >>= 1;
        }
    }

    /// The particle with the earliest event, and its time.
    #[inline(always)]
    pub fn top(&self) -> (usize, f64) {
        let i = self.node[1] as usize;
        (i, self.key[i])
    }
}
