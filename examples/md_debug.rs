use dsmc::md::{random_state, Engine, MdConfig, Event};
use dsmc::model::Material;
fn main() {
    let mat = Material::new(0.7, 0.5, 0.4).unwrap();
    let mut cfg = MdConfig::paper(mat, 3);
    cfg.particles = 400; cfg.sigma = 1.0; cfg.box_len = (400.0 * std::f64::consts::PI / 0.6f64).cbrt();
    let state = random_state(&cfg, 1).unwrap();
    let mut eng = Engine::new(mat, cfg.sigma, cfg.box_len, 0.0, state, 0.0).unwrap();
    let mut ev = [0u64; 3];
    for step in 0..50_000_000u64 {
        let e = eng.step();
        ev[e as usize] += 1;
        if step % 5_000_000 == 0 { println!("{step} t={:e} coll={} cross={} stale={} T={:e}", eng.time(), eng.stats.collisions, eng.stats.crossings, eng.stats.stale, eng.v2sum()/1200.0); }
    }
}
