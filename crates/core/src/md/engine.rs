//! The event-driven core: exact pair-collision and cell-crossing events of rough hard spheres in a periodic cube.
//!
//! Every particle keeps its position at its own last-update time (`t`) and is advanced lazily,
//! at collisions only: a crossing changes the cell, not the trajectory, and updates only the
//! wall time of the axis crossed. Each particle holds one predicted collision (partner and the partner's collision counter at
//! prediction time, so that a prediction made stale by the partner's later collision is
//! recognised when it comes up: lazy invalidation) and its next cell crossing. The tournament
//! tree orders particles by the earlier of the two. Cells are at least one diameter wide, so a
//! pair can only touch while in neighbouring cells: a collision costs two scans of 27 cells, a
//! crossing one scan of the 9 newly adjacent cells.
//!
//! Intruders (optional) are the last particles: their own radius (kept in the hot line, read
//! only by the mixed scans), mass, inertia and coefficients. An intruder–gas pair touches at
//! `(sigma + sigma0)/2` and collides by [`IntruderMaterial::collide_both`] (both spheres
//! change: at finite concentration the gas feels the intruders); two intruders touch at
//! `sigma0` and collide by the equal-sphere rule with the intruder's own `eps0, beta0, q0`. Cells
//! are then at least the largest contact distance wide. Without intruders the scans are the
//! same code as before (a const parameter), the mixed ones read the radii.

use super::MdError;
use super::tree::EventTree;
use crate::model::vec3::{self, V3, dot, norm2, sub};
use crate::model::{IntruderMaterial, Material, collide_rough, collide_smooth};

const NONE: u32 = u32::MAX;

/// Positions (any real coordinates; wrapped into the box), velocities and spins in velocity
/// units `s = (sigma/2) w`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MdState {
    pub pos: Vec<V3>,
    pub vel: Vec<V3>,
    pub spin: Vec<V3>,
}

/// What the last processed event was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    Collision,
    Crossing,
    /// A prediction invalidated by the partner's later collision (the particle was re-predicted).
    Stale,
}

/// Event counters of one engine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EngineStats {
    pub collisions: u64,
    /// Collisions made elastic by the TC model.
    pub tc_collisions: u64,
    pub crossings: u64,
    pub stale: u64,
    /// Intruder–gas collisions and intruder–intruder collisions (included in `collisions`).
    pub intruder_collisions: u64,
    pub intruder_pairs: u64,
}

/// The hot per-particle data, one cache line: position at the particle's own time `t`,
/// velocity, and the radius (read only when there are intruders).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Body {
    x: V3,
    t: f64,
    v: V3,
    a: f64,
}

/// The particle's own predictions, counters and cell (one cache line).
#[derive(Clone, Copy, Debug)]
struct Slot {
    /// Collisions so far (the key of lazy invalidation).
    count: u32,
    coll_t: f64,
    /// The earliest of `wall_t`, not before the time it was computed.
    cross_t: f64,
    /// When the trajectory meets the next cell wall along each axis: kept, so that a crossing
    /// recomputes only the axis it crossed.
    wall_t: [f64; 3],
    partner: u32,
    /// The partner's collision counter when the collision was predicted.
    pcount: u32,
    cc: [u16; 3],
    /// Axis of the next crossing times 2, plus 1 when moving towards larger coordinates.
    dir: u8,
}

/// Both halves of a particle in two adjacent cache lines: neighbour scans read only the first,
/// events of the particle itself both.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(128))]
struct Particle {
    b: Body,
    s: Slot,
}

// Body and Slot fill one cache line each
const _: () = assert!(std::mem::size_of::<Particle>() == 128);

/// The intruders' constants inside the engine.
#[derive(Clone, Copy, Debug)]
struct Mix {
    /// Intruder–gas rule and the TC model's elastic smooth version of it.
    im: IntruderMaterial,
    im_tc: IntruderMaterial,
    /// Intruder–intruder: the equal-sphere rule with `eps0, beta0, q0` (and its TC version).
    mat00: Material,
    mat00_tc: Material,
}

/// The event-driven hard-sphere system. The gas spheres have equal masses (their rule is
/// mass-free); intruders, if any, are the last particles.
pub struct Engine {
    mat: Material,
    /// The TC model's rule: elastic and smooth (keeps energy and leaves spins alone).
    tc_mat: Material,
    smooth: bool,
    sigma2: f64,
    l: f64,
    m: usize,
    cw: f64,
    n: usize,
    /// Gas spheres `0..n_gas`, intruders `n_gas..n`.
    n_gas: usize,
    mix: Option<Mix>,
    p: Vec<Particle>,
    spin: Vec<V3>,
    /// Time of each particle's last collision (TC model; read at collisions only).
    last_coll: Vec<f64>,
    /// Box images crossed (for unwrapped displacements) and the unwrapped position at the last
    /// [`Engine::reset_displacements`].
    img: Vec<[i32; 3]>,
    origin: Vec<V3>,
    /// Singly linked cell lists: the lists are short (about one particle), and the compact
    /// `next` array stays in L1 while neighbour scans walk it.
    head: Vec<u32>,
    next: Vec<u32>,
    /// `around[k][c]`: the cells at offsets -1, 0, +1 from cell coordinate `c` along axis `k`
    /// as index contributions (`c`, `c m`, `c m^2`) with the image shift of their particles,
    /// tabulated so that scans do no periodic wrapping.
    around: [Vec<[Near; 3]>; 3],
    tree: EventTree,
    t: f64,
    tc_dt: f64,
    /// `sum v^2` over the gas spheres (the intruders are not in it).
    v2sum: f64,
    /// `v2sum` when last summed afresh: the running sum is redone when it falls far below it
    /// (a fast-cooling or collapsing gas would otherwise lose it to cancellation).
    v2ref: f64,
    /// Velocities gathered for the observers (refreshed by [`Engine::velocities`]).
    vbuf: Vec<V3>,
    pub stats: EngineStats,
}

/// A neighbouring cell along one axis: cell index contribution and image shift.
type Near = (usize, f64);

/// Intruders among the engine's particles: the last `count` of them, `material` against the
/// gas in the gas's units (`m0/m`, `sigma0/sigma`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intruders {
    pub material: IntruderMaterial,
    pub count: usize,
}

impl Intruders {
    /// The largest contact distance over `sigma`: `sigma0` if two intruders can meet, else
    /// `(sigma + sigma0)/2`, and never less than the gas's own.
    pub fn max_contact(&self) -> f64 {
        let s = self.material.size_ratio;
        let c = if self.count >= 2 { s } else { 0.5 * (1.0 + s) };
        c.max(1.0).max(0.5 * (1.0 + s))
    }
}

/// Cells per side: width at least `sigma` and about `target` wide.
pub fn cells_per_side(box_len: f64, sigma: f64, target: f64) -> usize {
    ((box_len / target.max(sigma)).floor() as usize).clamp(1, 1 << 10)
}

impl Engine {
    /// Builds the system from `state` (positions are wrapped into `[0, L)`) with cells about
    /// `cell_target` wide; overlapping spheres are rejected. `tc_dt` is the TC-model duration
    /// (0: off).
    pub fn new(
        mat: Material,
        sigma: f64,
        box_len: f64,
        cell_target: f64,
        state: MdState,
        tc_dt: f64,
    ) -> Result<Self, MdError> {
        Self::with_intruders(mat, sigma, box_len, cell_target, state, tc_dt, None)
    }

    /// As [`Engine::new`], with `intruders` as the last particles of `state` (cells at least
    /// the largest contact distance wide; overlaps judged against each pair's own contact
    /// distance).
    pub fn with_intruders(
        mat: Material,
        sigma: f64,
        box_len: f64,
        cell_target: f64,
        state: MdState,
        tc_dt: f64,
        intruders: Option<Intruders>,
    ) -> Result<Self, MdError> {
        let n = state.pos.len();
        if state.vel.len() != n || state.spin.len() != n {
            return Err(MdError::BadInput {
                field: "state",
                value: format!(
                    "{} positions, {} velocities, {} spins",
                    n,
                    state.vel.len(),
                    state.spin.len()
                ),
                allowed: "equal lengths".into(),
            });
        }
        if n < 2 || n >= NONE as usize {
            return Err(MdError::BadInput {
                field: "particles",
                value: n.to_string(),
                allowed: "2 ..= 4e9".into(),
            });
        }
        if !(box_len.is_finite() && sigma.is_finite() && sigma > 0.0 && box_len >= 2.0 * sigma) {
            return Err(MdError::BadInput {
                field: "box_len",
                value: box_len.to_string(),
                allowed: format!(">= 2 sigma = {}", 2.0 * sigma),
            });
        }
        let (n_gas, mix, reach) = match intruders {
            None => (n, None, sigma),
            Some(it) => {
                let im = it.material;
                if it.count == 0 || it.count + 2 > n {
                    return Err(MdError::BadInput {
                        field: "intruder.count",
                        value: it.count.to_string(),
                        allowed: format!("1 ..= {} (at least two gas spheres)", n.max(2) - 2),
                    });
                }
                if im.q != mat.q || (mat.is_smooth() && !im.is_smooth()) {
                    return Err(MdError::BadInput {
                        field: "intruder.beta",
                        value: im.beta0.to_string(),
                        allowed: "an intruder material made for this gas (a smooth gas needs a smooth intruder)".into(),
                    });
                }
                let reach = sigma * it.max_contact();
                if box_len < 2.0 * reach {
                    return Err(MdError::BadInput {
                        field: "intruder.size_ratio",
                        value: im.size_ratio.to_string(),
                        allowed: format!(
                            "contact distances up to half the box ({})",
                            0.5 * box_len
                        ),
                    });
                }
                let tc = |e: f64, b: f64| {
                    IntruderMaterial::new(&mat, im.mass_ratio, im.size_ratio, im.q0, e, b)
                        .expect("a valid intruder stays valid with other coefficients")
                };
                let m00 = |e: f64, b: f64| {
                    Material::new(e, b, im.q0).expect("the intruder's coefficients are valid")
                };
                let mix = Mix {
                    im,
                    im_tc: tc(1.0, -1.0),
                    mat00: m00(im.eps0, im.beta0),
                    mat00_tc: m00(1.0, -1.0),
                };
                (n - it.count, Some(mix), reach)
            }
        };
        let finite = |a: &[V3]| a.iter().all(|x| x.iter().all(|c| c.is_finite()));
        if !(finite(&state.pos) && finite(&state.vel) && finite(&state.spin)) {
            return Err(MdError::BadInput {
                field: "state",
                value: "non-finite entry".into(),
                allowed: "finite".into(),
            });
        }
        let m = cells_per_side(box_len, reach, cell_target);
        let cw = box_len / m as f64;
        let sigma0 = intruders.map_or(sigma, |it| sigma * it.material.size_ratio);
        let slot = Slot {
            count: 0,
            coll_t: f64::INFINITY,
            cross_t: f64::INFINITY,
            wall_t: [f64::INFINITY; 3],
            partner: NONE,
            pcount: 0,
            cc: [0; 3],
            dir: 0,
        };
        let mut parts = vec![
            Particle {
                b: Body::default(),
                s: slot
            };
            n
        ];
        for i in 0..n {
            let mut p = state.pos[i];
            for k in 0..3 {
                p[k] = p[k].rem_euclid(box_len);
                if p[k] >= box_len {
                    p[k] = 0.0;
                }
                parts[i].s.cc[k] = ((p[k] / cw) as usize).min(m - 1) as u16;
            }
            parts[i].b = Body {
                x: p,
                t: 0.0,
                v: state.vel[i],
                a: 0.5 * if i < n_gas { sigma } else { sigma0 },
            };
        }
        let tc_mat = Material::new(1.0, -1.0, mat.q).expect("elastic smooth material is valid");
        let v2sum = state.vel[..n_gas].iter().map(|v| norm2(*v)).sum();
        let origin = parts.iter().map(|p| p.b.x).collect();
        let mut e = Engine {
            mat,
            tc_mat,
            smooth: mat.is_smooth(),
            sigma2: sigma * sigma,
            l: box_len,
            m,
            cw,
            n,
            n_gas,
            mix,
            p: parts,
            spin: state.spin,
            last_coll: vec![f64::NEG_INFINITY; n],
            img: vec![[0; 3]; n],
            origin,
            head: vec![NONE; m * m * m],
            next: vec![NONE; n],
            around: Default::default(),
            tree: EventTree::new(n),
            t: 0.0,
            tc_dt,
            v2sum,
            v2ref: v2sum,
            vbuf: Vec::new(),
            stats: EngineStats::default(),
        };
        for k in 0..3 {
            let stride = m.pow(k as u32);
            e.around[k] = (0..m as u32)
                .map(|c| {
                    [-1, 0, 1].map(|d| {
                        let (cd, s) = e.wrap(c, d);
                        (cd as usize * stride, s)
                    })
                })
                .collect();
        }
        for i in 0..n {
            e.link(i);
        }
        if e.mix.is_some() {
            if let Some((i, j, x)) = e.closest_contact().filter(|&(_, _, x)| x < 1.0 - 1e-12) {
                return Err(MdError::BadInput {
                    field: "state",
                    value: format!(
                        "spheres {i} and {j} overlap (distance {x} of their contact distance)"
                    ),
                    allowed: "non-overlapping spheres".into(),
                });
            }
        } else if let Some((i, j, d)) = e
            .closest_pair()
            .filter(|&(_, _, d)| d < sigma * (1.0 - 1e-12))
        {
            return Err(MdError::BadInput {
                field: "state",
                value: format!("spheres {i} and {j} overlap (distance {d} < sigma {sigma})"),
                allowed: "non-overlapping spheres".into(),
            });
        }
        e.rebuild();
        Ok(e)
    }

    pub fn len(&self) -> usize {
        self.n
    }
    /// Gas spheres (`0..n_gas`; the intruders follow).
    pub fn n_gas(&self) -> usize {
        self.n_gas
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn cells_per_side(&self) -> usize {
        self.m
    }
    pub fn cell_width(&self) -> f64 {
        self.cw
    }
    /// Current velocities (gathered into a buffer owned by the engine).
    pub fn velocities(&mut self) -> &[V3] {
        self.vbuf.clear();
        self.vbuf.extend(self.p.iter().map(|p| p.b.v));
        &self.vbuf
    }
    /// Velocity of `i` (constant between its collisions).
    #[inline]
    pub fn velocity(&self, i: usize) -> V3 {
        self.p[i].b.v
    }
    pub fn spins(&self) -> &[V3] {
        &self.spin
    }
    /// Velocities and spins together (for the moment observers).
    pub fn velocities_and_spins(&mut self) -> (&[V3], &[V3]) {
        self.vbuf.clear();
        self.vbuf.extend(self.p.iter().map(|p| p.b.v));
        (&self.vbuf, &self.spin)
    }
    /// `sum v^2` over the gas spheres, kept up to date at every collision.
    pub fn v2sum(&self) -> f64 {
        self.v2sum
    }
    /// Sets the TC-model duration (engine time units).
    pub fn set_tc(&mut self, tc_dt: f64) {
        self.tc_dt = tc_dt;
    }
    /// Moves the clock to `t` without an event (`t` must not pass the next event).
    pub fn set_time(&mut self, t: f64) {
        debug_assert!(t <= self.tree.top().1);
        self.t = t;
    }

    #[inline(always)]
    fn cell_index(&self, c: [u16; 3]) -> usize {
        (c[2] as usize * self.m + c[1] as usize) * self.m + c[0] as usize
    }

    fn link(&mut self, i: usize) {
        let c = self.cell_index(self.p[i].s.cc);
        self.next[i] = self.head[c];
        self.head[c] = i as u32;
    }

    fn unlink(&mut self, i: usize) {
        let c = self.cell_index(self.p[i].s.cc);
        let nx = self.next[i];
        if self.head[c] == i as u32 {
            self.head[c] = nx;
            return;
        }
        let mut j = self.head[c];
        while j != NONE {
            let after = self.next[j as usize];
            if after == i as u32 {
                self.next[j as usize] = nx;
                return;
            }
            j = after;
        }
        debug_assert!(false, "particle {i} missing from its cell list");
    }

    /// Position of `i` at the current time (not wrapped).
    #[inline(always)]
    fn pos_now(&self, i: usize) -> V3 {
        let b = &self.p[i].b;
        let dt = self.t - b.t;
        [
            b.x[0] + b.v[0] * dt,
            b.x[1] + b.v[1] * dt,
            b.x[2] + b.v[2] * dt,
        ]
    }

    #[inline(always)]
    fn advance(&mut self, i: usize) {
        let x = self.pos_now(i);
        let b = &mut self.p[i].b;
        b.x = x;
        b.t = self.t;
    }

    /// Neighbour cell along one axis: index and the image shift to add to its particles.
    #[inline(always)]
    fn wrap(&self, c: u32, d: i32) -> (u32, f64) {
        let k = c as i32 + d;
        if k < 0 {
            ((self.m - 1) as u32, -self.l)
        } else if k >= self.m as i32 {
            (0, self.l)
        } else {
            (k as u32, 0.0)
        }
    }

    /// Earliest collision of `i` (at `xi`, `vi`) with the particles of one cell list from `j`
    /// (image `shift`).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_list<const MIX: bool>(
        &self,
        i: usize,
        xi: V3,
        vi: V3,
        ai: f64,
        mut j: u32,
        shift: V3,
        best: &mut (f64, u32),
    ) {
        while j != NONE {
            let ju = j as usize;
            let bj = &self.p[ju].b;
            if ju != i {
                let dtj = self.t - bj.t;
                let r = [
                    xi[0] - (bj.x[0] + bj.v[0] * dtj + shift[0]),
                    xi[1] - (bj.x[1] + bj.v[1] * dtj + shift[1]),
                    xi[2] - (bj.x[2] + bj.v[2] * dtj + shift[2]),
                ];
                let v = sub(vi, bj.v);
                let b = dot(r, v);
                if b < 0.0 {
                    let v2 = norm2(v);
                    let c = if MIX {
                        let s = ai + bj.a;
                        norm2(r) - s * s
                    } else {
                        norm2(r) - self.sigma2
                    };
                    let disc = b * b - v2 * c;
                    if disc > 0.0 {
                        // stable root; an approaching pair that already overlaps by round-off
                        // (c < 0) collides at once
                        let dt = (c / (disc.sqrt() - b)).max(0.0);
                        if self.t + dt < best.0 {
                            *best = (self.t + dt, j);
                        }
                    }
                }
            }
            j = self.next[ju];
        }
    }

    /// Scans the cells `ax[0] x ax[1] x ax[2]` (index contributions and image shifts per axis,
    /// z outermost) for collisions of `i`. Fixed-size arrays: the loops unroll completely.
    #[inline(always)]
    fn scan<const NX: usize, const NY: usize, const NZ: usize>(
        &self,
        i: usize,
        ax: ([Near; NX], [Near; NY], [Near; NZ]),
        best: &mut (f64, u32),
    ) {
        if self.mix.is_some() {
            self.scan_cells::<true, NX, NY, NZ>(i, ax, best)
        } else {
            self.scan_cells::<false, NX, NY, NZ>(i, ax, best)
        }
    }

    #[inline(always)]
    fn scan_cells<const MIX: bool, const NX: usize, const NY: usize, const NZ: usize>(
        &self,
        i: usize,
        ax: ([Near; NX], [Near; NY], [Near; NZ]),
        best: &mut (f64, u32),
    ) {
        let xi = self.pos_now(i);
        let vi = self.p[i].b.v;
        let ai = self.p[i].b.a;
        for &(cz, sz) in &ax.2 {
            for &(cy, sy) in &ax.1 {
                for &(cx, sx) in &ax.0 {
                    let h = self.head[cz + cy + cx];
                    self.scan_list::<MIX>(i, xi, vi, ai, h, [sx, sy, sz], best);
                }
            }
        }
    }

    /// The three cells around `i`'s along each axis.
    #[inline(always)]
    fn around3(&self, i: usize) -> [[Near; 3]; 3] {
        let c = self.p[i].s.cc;
        [
            self.around[0][c[0] as usize],
            self.around[1][c[1] as usize],
            self.around[2][c[2] as usize],
        ]
    }

    #[inline(always)]
    fn store_collision(&mut self, i: usize, best: (f64, u32)) {
        let pc = if best.1 == NONE {
            0
        } else {
            self.p[best.1 as usize].s.count
        };
        let s = &mut self.p[i].s;
        s.coll_t = best.0;
        s.partner = best.1;
        s.pcount = pc;
    }

    /// Full collision prediction of `i` over its 27 neighbour cells.
    fn predict_collision(&mut self, i: usize) {
        let mut best = (f64::INFINITY, NONE);
        let [x, y, z] = self.around3(i);
        self.scan(i, (x, y, z), &mut best);
        self.store_collision(i, best);
    }

    /// When `i`'s trajectory meets the next wall along axis `k` of its cell.
    #[inline(always)]
    fn wall_time(&self, i: usize, k: usize) -> f64 {
        let (b, c) = (&self.p[i].b, self.p[i].s.cc[k]);
        // the same arithmetic as a branch per sign, with selects: the signs are coin tosses
        let up = b.v[k] > 0.0;
        let wall = (c + up as u16) as f64 * self.cw;
        let t = b.t + (wall - b.x[k]) / b.v[k];
        if b.v[k] == 0.0 { f64::INFINITY } else { t }
    }

    /// Next cell crossing of `i` from the kept wall times.
    #[inline(always)]
    fn next_crossing(&mut self, i: usize) {
        let now = self.t;
        let Particle { b, s } = &mut self.p[i];
        // minima by `minsd` and integer selects: which wall comes first is a coin toss
        let w = s.wall_t;
        let d = vec3::each(|k| 2 * k as u8 + (b.v[k] > 0.0) as u8);
        let dir = if w[1] < w[0] { d[1] } else { d[0] };
        let w01 = w[0].min(w[1]);
        let dir = if w[2] < w01 { d[2] } else { dir };
        let best = w01.min(w[2]);
        // round-off may put a particle a hair past its wall: cross now, never in the past
        s.cross_t = best.max(now);
        s.dir = dir;
    }

    /// Next cell crossing of `i` after its trajectory changed.
    #[inline(always)]
    fn predict_crossing(&mut self, i: usize) {
        self.p[i].s.wall_t = vec3::each(|k| self.wall_time(i, k));
        self.next_crossing(i);
    }

    #[inline(always)]
    fn schedule(&mut self, i: usize) {
        let s = &self.p[i].s;
        self.tree.update(i, s.coll_t.min(s.cross_t));
    }

    /// [`Engine::schedule`] for the particle whose event is being processed.
    #[inline(always)]
    fn schedule_top(&mut self, i: usize) {
        let s = &self.p[i].s;
        self.tree.update_top(i, s.coll_t.min(s.cross_t));
    }

    /// Recomputes every prediction (after the state changed globally).
    fn rebuild(&mut self) {
        for i in 0..self.n {
            self.advance(i);
        }
        for i in 0..self.n {
            self.predict_collision(i);
            self.predict_crossing(i);
            let s = &self.p[i].s;
            self.tree.set_key(i, s.coll_t.min(s.cross_t));
        }
        self.tree.build();
    }

    /// Time of the next event.
    #[inline(always)]
    pub fn next_time(&self) -> f64 {
        self.tree.top().1
    }

    /// Processes the next event (the clock moves to its time).
    #[inline]
    pub fn step(&mut self) -> Event {
        let (i, t) = self.tree.top();
        self.t = t;
        let s = self.p[i].s;
        if s.coll_t <= s.cross_t {
            let j = s.partner as usize;
            if self.p[j].s.count != s.pcount {
                self.stats.stale += 1;
                self.predict_collision(i);
                self.schedule_top(i);
                return Event::Stale;
            }
            self.collide(i, j);
            Event::Collision
        } else {
            self.cross(i);
            Event::Crossing
        }
    }

    fn collide(&mut self, i: usize, j: usize) {
        self.advance(i);
        self.advance(j);
        let mut r = sub(self.p[i].b.x, self.p[j].b.x);
        // minimum image: |r| = sigma <= L/2 at contact
        for x in r.iter_mut() {
            if *x > 0.5 * self.l {
                *x -= self.l;
            } else if *x < -0.5 * self.l {
                *x += self.l;
            }
        }
        let d = norm2(r).sqrt();
        let e = [r[0] / d, r[1] / d, r[2] / d];
        let tc = self.t - self.last_coll[i] < self.tc_dt || self.t - self.last_coll[j] < self.tc_dt;
        if self.mix.is_some() && (i >= self.n_gas || j >= self.n_gas) {
            self.collide_intruder(i, j, e, tc);
        } else {
            let mat = if tc { &self.tc_mat } else { &self.mat };
            let (mut vi, mut vj) = (self.p[i].b.v, self.p[j].b.v);
            let before = norm2(vi) + norm2(vj);
            if self.smooth || tc {
                collide_smooth(mat, e, &mut vi, &mut vj);
            } else {
                let (mut si, mut sj) = (self.spin[i], self.spin[j]);
                collide_rough(mat, e, &mut vi, &mut vj, &mut si, &mut sj);
                self.spin[i] = si;
                self.spin[j] = sj;
            }
            self.p[i].b.v = vi;
            self.p[j].b.v = vj;
            self.v2sum += norm2(vi) + norm2(vj) - before;
        }
        if self.v2sum < 1e-6 * self.v2ref {
            self.v2sum = self.p[..self.n_gas].iter().map(|p| norm2(p.b.v)).sum();
            self.v2ref = self.v2sum;
        }
        self.p[i].s.count = self.p[i].s.count.wrapping_add(1);
        self.p[j].s.count = self.p[j].s.count.wrapping_add(1);
        self.last_coll[i] = self.t;
        self.last_coll[j] = self.t;
        self.stats.collisions += 1;
        self.stats.tc_collisions += tc as u64;
        for k in [i, j] {
            self.predict_collision(k);
            self.predict_crossing(k);
        }
        // i is still at the top of the tree until it is rescheduled
        self.schedule_top(i);
        self.schedule(j);
    }

    /// A collision with at least one intruder; `e` is the unit vector from `j` to `i`.
    fn collide_intruder(&mut self, i: usize, j: usize, e: V3, tc: bool) {
        let mix = self.mix.expect("only with intruders");
        let (gi, gj) = (i < self.n_gas, j < self.n_gas);
        if !gi && !gj {
            // two intruders: equal spheres, the gas's rule with the intruder's coefficients
            let mat = if tc { &mix.mat00_tc } else { &mix.mat00 };
            let (mut vi, mut vj) = (self.p[i].b.v, self.p[j].b.v);
            if self.smooth || tc || mat.is_smooth() {
                collide_smooth(mat, e, &mut vi, &mut vj);
            } else {
                let (mut si, mut sj) = (self.spin[i], self.spin[j]);
                collide_rough(mat, e, &mut vi, &mut vj, &mut si, &mut sj);
                self.spin[i] = si;
                self.spin[j] = sj;
            }
            self.p[i].b.v = vi;
            self.p[j].b.v = vj;
            self.stats.intruder_pairs += 1;
            return;
        }
        // intruder o and gas sphere g; n from the intruder's centre to the gas sphere's
        let (o, g, n) = if gi {
            (j, i, e)
        } else {
            (i, j, [-e[0], -e[1], -e[2]])
        };
        let im = if tc { &mix.im_tc } else { &mix.im };
        let (mut v0, mut v1) = (self.p[o].b.v, self.p[g].b.v);
        let before = norm2(v1);
        if self.smooth {
            // smooth gas, smooth intruder: no spins (eta01 = 0)
            let (mut s0, mut s1) = ([0.0; 3], [0.0; 3]);
            im.collide_both(n, &mut v0, &mut s0, &mut v1, &mut s1);
        } else {
            let (mut s0, mut s1) = (self.spin[o], self.spin[g]);
            im.collide_both(n, &mut v0, &mut s0, &mut v1, &mut s1);
            self.spin[o] = s0;
            self.spin[g] = s1;
        }
        self.p[o].b.v = v0;
        self.p[g].b.v = v1;
        self.v2sum += norm2(v1) - before;
        self.stats.intruder_collisions += 1;
    }

    fn cross(&mut self, i: usize) {
        self.tree.prefetch_path(i);
        self.stats.crossings += 1;
        // the trajectory goes on unchanged: the particle keeps its reference point (x, t)
        self.unlink(i);
        let dir = self.p[i].s.dir;
        let k = (dir / 2) as usize;
        let up = dir & 1 == 1;
        // one step up or down (a select), then the rare wrap through the periodic boundary
        let c = self.p[i].s.cc[k] as i64 + if up { 1 } else { -1 };
        let c = if c == self.m as i64 {
            self.p[i].b.x[k] -= self.l;
            self.img[i][k] += 1;
            0
        } else if c < 0 {
            self.p[i].b.x[k] += self.l;
            self.img[i][k] -= 1;
            (self.m - 1) as u16
        } else {
            c as u16
        };
        self.p[i].s.cc[k] = c;
        self.link(i);
        self.p[i].s.wall_t[k] = self.wall_time(i, k);
        self.next_crossing(i);
        // The trajectory is unchanged: a still-valid prediction stays the best over the cells
        // already scanned, and only the slab of newly adjacent cells needs a look.
        let (p, pc, ct) = (self.p[i].s.partner, self.p[i].s.pcount, self.p[i].s.coll_t);
        if p == NONE || self.p[p as usize].s.count == pc {
            let [x, y, z] = self.around3(i);
            let d = if up { 2 } else { 0 };
            let mut best = (ct, p);
            match k {
                0 => self.scan(i, ([x[d]], y, z), &mut best),
                1 => self.scan(i, (x, [y[d]], z), &mut best),
                _ => self.scan(i, (x, y, [z[d]]), &mut best),
            }
            if best.1 != p {
                self.store_collision(i, best);
            }
        } else {
            self.predict_collision(i);
        }
        self.schedule_top(i);
    }

    /// Brings every particle to the current time, applies `v <- lambda (v - shift)`,
    /// `s <- lambda s`, restarts the clock at 0 and re-predicts everything. Times scale by
    /// `1/lambda`, which keeps the TC model's memory consistent.
    pub fn rescale(&mut self, lambda: f64, shift: V3) {
        let t = self.t;
        for i in 0..self.n {
            self.advance(i);
            let b = &mut self.p[i].b;
            b.t = 0.0;
            for k in 0..3 {
                b.v[k] = lambda * (b.v[k] - shift[k]);
                self.spin[i][k] *= lambda;
            }
            self.last_coll[i] = (self.last_coll[i] - t) / lambda;
        }
        self.t = 0.0;
        self.v2sum = self.p[..self.n_gas].iter().map(|p| norm2(p.b.v)).sum();
        self.v2ref = self.v2sum;
        self.rebuild();
    }

    /// Unwrapped position of `i` now.
    #[inline]
    fn unwrapped(&self, i: usize) -> V3 {
        let (p, im) = (self.pos_now(i), self.img[i]);
        [
            p[0] + self.l * im[0] as f64,
            p[1] + self.l * im[1] as f64,
            p[2] + self.l * im[2] as f64,
        ]
    }

    /// Displacement of `i` since the last reset (unwrapped), now.
    #[inline]
    pub fn displacement(&self, i: usize) -> V3 {
        sub(self.unwrapped(i), self.origin[i])
    }

    /// Restarts every displacement at 0 (now).
    pub fn reset_displacements(&mut self) {
        for i in 0..self.n {
            self.origin[i] = self.unwrapped(i);
        }
    }

    /// Position of `i` now, wrapped into the box.
    pub fn position(&self, i: usize) -> V3 {
        let x = self.pos_now(i);
        vec3::each(|k| x[k].rem_euclid(self.l))
    }

    /// Particles per cell (cells of the event engine).
    pub fn cell_occupation(&self, out: &mut Vec<u32>) {
        out.clear();
        out.resize(self.head.len(), 0);
        for p in &self.p {
            out[self.cell_index(p.s.cc)] += 1;
        }
    }

    /// Mass of particle `i` over the gas's.
    #[inline]
    pub fn mass_ratio(&self, i: usize) -> f64 {
        match &self.mix {
            Some(x) if i >= self.n_gas => x.im.mass_ratio,
            _ => 1.0,
        }
    }

    /// `sum m v^2/2 + q m s^2/2` per unit gas mass (intruders with their `m0, q0`).
    pub fn energy(&self) -> f64 {
        let q = self.mat.q;
        let gas: f64 = self.p[..self.n_gas]
            .iter()
            .zip(&self.spin)
            .map(|(p, s)| 0.5 * norm2(p.b.v) + 0.5 * q * norm2(*s))
            .sum();
        match &self.mix {
            None => gas,
            Some(x) => {
                let (m0, q0) = (x.im.mass_ratio, x.im.q0);
                gas + self.p[self.n_gas..]
                    .iter()
                    .zip(&self.spin[self.n_gas..])
                    .map(|(p, s)| 0.5 * m0 * (norm2(p.b.v) + q0 * norm2(*s)))
                    .sum::<f64>()
            }
        }
    }

    /// Total momentum per unit gas mass (intruders weighted by `m0/m`).
    pub fn momentum(&self) -> V3 {
        let mut p = [0.0; 3];
        for (i, q) in self.p.iter().enumerate() {
            let w = self.mass_ratio(i);
            for k in 0..3 {
                p[k] += w * q.b.v[k];
            }
        }
        p
    }

    /// The closest pair now (minimum image), through the cell lists: `(i, j, distance)`.
    pub fn closest_pair(&self) -> Option<(usize, usize, f64)> {
        self.closest_by(|_, _, d| d)
    }

    /// The pair nearest to touching now: `(i, j, distance / contact distance)` (each pair's
    /// own contact distance: `sigma`, `(sigma + sigma0)/2` or `sigma0`).
    pub fn closest_contact(&self) -> Option<(usize, usize, f64)> {
        let b = &self.p;
        self.closest_by(|i, j, d| d / (b[i].b.a + b[j].b.a))
    }

    fn closest_by(&self, metric: impl Fn(usize, usize, f64) -> f64) -> Option<(usize, usize, f64)> {
        let mut best: Option<(usize, usize, f64)> = None;
        let now: Vec<V3> = (0..self.n).map(|i| self.pos_now(i)).collect();
        for i in 0..self.n {
            let c = self.p[i].s.cc;
            for dz in -1..=1 {
                let (cz, _) = self.wrap(c[2] as u32, dz);
                for dy in -1..=1 {
                    let (cy, _) = self.wrap(c[1] as u32, dy);
                    for dx in -1..=1 {
                        let (cx, _) = self.wrap(c[0] as u32, dx);
                        let mut j = self.head[self.cell_index([cx as u16, cy as u16, cz as u16])];
                        while j != NONE {
                            let ju = j as usize;
                            if ju > i {
                                let mut r = sub(now[i], now[ju]);
                                for x in r.iter_mut() {
                                    *x -= self.l * (*x / self.l).round();
                                }
                                let d = metric(i, ju, norm2(r).sqrt());
                                if best.is_none_or(|b| d < b.2) {
                                    best = Some((i, ju, d));
                                }
                            }
                            j = self.next[ju];
                        }
                    }
                }
            }
        }
        best
    }
}
