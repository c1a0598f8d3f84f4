//! Intruders in the event-driven MD: the unequal collision as the engine performs it (units:
//! the MD's `sigma = 2`, a mass unit of its own, spins in velocity units), conservation over
//! many collisions of an elastic mixture, equipartition of an elastic intruder in an elastic
//! gas, an intruder identical to the gas measuring the gas, and bad input named.

use crate::common::{assert_close, est, run_in, stderr};
use dsmc::dsmc::Control;
use dsmc::md::{Engine, Intruders, MdConfig, MdError, MdState, random_state, run_md};
use dsmc::model::vec3::{V3, cross, dot, norm2, sub};
use dsmc::model::{IntruderMaterial, Material};

fn intruders(
    gas: &Material,
    m0: f64,
    s0: f64,
    q0: f64,
    eps0: f64,
    beta0: f64,
    count: usize,
) -> Intruders {
    Intruders {
        material: IntruderMaterial::new(gas, m0, s0, q0, eps0, beta0).unwrap(),
        count,
    }
}

/// A box of `n` spheres at packing fraction `phi` (gas spheres counted), `sigma = 2`, mass 1.5
/// (neither is 1: the engine's units must not matter).
fn config(mat: Material, n: usize, phi: f64, seed: u64, it: Option<Intruders>) -> MdConfig {
    let mut cfg = MdConfig::paper(mat, seed);
    cfg.particles = n;
    cfg.sigma = 2.0;
    cfg.mass = 1.5;
    cfg.box_len = (n as f64 * std::f64::consts::PI * 8.0 / (6.0 * phi)).cbrt();
    cfg.intruder = it;
    cfg
}

/// Pair energy and momentum in the gas's mass unit, spins in velocity units.
fn pair(im: &IntruderMaterial, v0: V3, s0: V3, v1: V3, s1: V3) -> (f64, V3) {
    let m0 = im.mass_ratio;
    let e = 0.5 * (m0 * norm2(v0) + im.q0 * m0 * norm2(s0) + norm2(v1) + im.q * norm2(s1));
    (e, std::array::from_fn(|k| m0 * v0[k] + v1[k]))
}

/// One intruder–gas collision in the engine (sigma = 2, sigma0 = 3: contact at 2.5) against the
/// rule applied by hand at the contact the test computes itself: the engine's conversion of
/// lengths and spins is the rule's. Momentum is kept always, energy for eps0 = 1, beta0 = +-1.
#[test]
fn one_unequal_collision_in_the_engine_is_the_rule_and_conserves() {
    for (beta, eps0, beta0) in [
        (0.9, 0.7, 0.3),
        (1.0, 1.0, 1.0),
        (1.0, 1.0, -1.0),
        (-1.0, 1.0, -1.0),
    ] {
        let gas = Material::new(1.0, beta, 0.4).unwrap();
        let im = IntruderMaterial::new(&gas, 3.7, 1.5, 0.25, eps0, beta0).unwrap();
        let (sigma, sigma0) = (2.0, 3.0);
        let contact = 0.5 * (sigma + sigma0);
        // gas spheres 0 and 1 (1 far away, at rest), the intruder is particle 2
        let x0: V3 = [10.0, 10.0, 10.0];
        let x1: V3 = [14.0, 10.7, 9.6];
        let (v0, v1): (V3, V3) = ([1.0, 0.2, -0.1], [-0.5, 0.05, 0.1]);
        let spin_on = beta > -1.0;
        let (s0, s1): (V3, V3) = if spin_on {
            ([0.3, -0.7, 0.2], [-0.4, 0.1, 0.9])
        } else {
            ([0.0; 3], [0.0; 3])
        };
        let state = MdState {
            pos: vec![x1, [30.0, 30.0, 30.0], x0],
            vel: vec![v1, [0.0; 3], v0],
            spin: vec![s1, [0.0; 3], s0],
        };
        let it = Intruders {
            material: im,
            count: 1,
        };
        let mut eng = Engine::with_intruders(gas, sigma, 40.0, 0.0, state, 0.0, Some(it)).unwrap();
        let (e_before, p_before) = (eng.energy(), eng.momentum());
        while eng.stats.collisions == 0 {
            eng.step();
        }
        assert_eq!(eng.stats.intruder_collisions, 1);
        // contact time and normal by hand: |r + g t| = contact, r = x1 - x0, g = v1 - v0
        let (r, g) = (sub(x1, x0), sub(v1, v0));
        let (a, b, c) = (norm2(g), dot(r, g), norm2(r) - contact * contact);
        let t = (-b - (b * b - a * c).sqrt()) / a;
        let rc: V3 = std::array::from_fn(|k| r[k] + g[k] * t);
        let n: V3 = rc.map(|x| x / norm2(rc).sqrt());
        let (mut w0, mut u0, mut w1, mut u1) = (v0, s0, v1, s1);
        im.collide_both(n, &mut w0, &mut u0, &mut w1, &mut u1);
        let vel = eng.velocities().to_vec();
        let spin = eng.spins().to_vec();
        for k in 0..3 {
            for (got, want) in [
                (vel[2][k], w0[k]),
                (vel[0][k], w1[k]),
                (spin[2][k], if spin_on { u0[k] } else { s0[k] }),
                (spin[0][k], if spin_on { u1[k] } else { s1[k] }),
            ] {
                assert!((got - want).abs() < 1e-12, "beta {beta}: {got} vs {want}");
            }
        }
        let (e0, p0) = pair(&im, v0, s0, v1, s1);
        let (e1, p1) = pair(&im, vel[2], spin[2], vel[0], spin[0]);
        for k in 0..3 {
            assert!((p0[k] - p1[k]).abs() < 1e-14, "momentum");
            assert!(
                (eng.momentum()[k] - p_before[k]).abs() < 1e-14,
                "engine momentum"
            );
        }
        // the tangential relative contact velocity n x (s0 + s1) reverses with beta0
        let gc = |v0: V3, v1: V3, s0: V3, s1: V3| -> V3 {
            let nxs = cross(n, [s0[0] + s1[0], s0[1] + s1[1], s0[2] + s1[2]]);
            std::array::from_fn(|k| v0[k] - v1[k] - nxs[k])
        };
        let (ga, gb) = (gc(v0, v1, s0, s1), gc(vel[2], vel[0], spin[2], spin[0]));
        assert!((dot(gb, n) + eps0 * dot(ga, n)).abs() < 1e-12);
        let de = im.energy_loss(n, v0, v1, s0, s1);
        println!(
            "beta {beta}, eps0 {eps0}, beta0 {beta0}: t = {t:.6}, pair energy {e0:.12} -> {e1:.12} (rule's loss {de:.3e}), \
             engine energy {e_before:.12} -> {:.12}",
            eng.energy()
        );
        assert!((e0 - e1 - de).abs() < 1e-13);
        if eps0 == 1.0 && beta0.abs() == 1.0 {
            assert!((e0 - e1).abs() < 1e-13 && (eng.energy() - e_before).abs() < 1e-13);
        }
    }
}

/// An elastic mixture (eps = eps0 = 1, beta = beta0 = +-1, or a smooth intruder in a rough gas)
/// keeps energy and momentum over 3e5 collisions, with intruder–gas and intruder–intruder
/// collisions, and no pair ever comes closer than its own contact distance.
#[test]
fn elastic_mixture_keeps_energy_momentum_and_contact_distances() {
    for (beta, beta0) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
        let gas = Material::new(1.0, beta, 0.4).unwrap();
        let it = intruders(&gas, 3.7, 1.6, 0.25, 1.0, beta0, 40);
        let cfg = config(gas, 400, 0.1, 5, Some(it));
        let state = random_state(&cfg, 0).unwrap();
        let mut eng =
            Engine::with_intruders(gas, cfg.sigma, cfg.box_len, 0.0, state, 0.0, Some(it)).unwrap();
        let (e0, p0) = (eng.energy(), eng.momentum());
        assert!(
            p0.iter().all(|p| p.abs() < 1e-12),
            "initial momentum {p0:?}"
        );
        while eng.stats.collisions < 300_000 {
            eng.step();
        }
        let (e1, p1) = (eng.energy(), eng.momentum());
        let (_, _, closest) = eng.closest_contact().unwrap();
        let drift = (e1 - e0).abs() / e0;
        let dp = (0..3).map(|k| (p1[k] - p0[k]).abs()).fold(0.0, f64::max) / 400.0;
        println!(
            "beta {beta}, beta0 {beta0}: energy drift {drift:.2e}, momentum change per sphere {dp:.2e}, \
             closest pair at {closest:.15} of contact, stats {:?}",
            eng.stats
        );
        assert!(drift < 1e-9 && dp < 1e-12);
        assert!(closest > 1.0 - 1e-9, "overlap {closest}");
        assert!(eng.stats.intruder_collisions > 10_000 && eng.stats.intruder_pairs > 100);
    }
}

/// Elastic intruders in an elastic rough gas, started out of equilibrium (T0 = 3 T, R0 = R/100,
/// R = 0.3 T), reach equipartition: T0/T and R0/R at their equilibrium values within 3 standard
/// errors (batch means after a transient of 60 collisions per sphere). The total momentum is
/// held at zero, so the exact equilibrium is `T0/T = (1 - m0/M)/(1 - m/M)` (`M` the total mass:
/// 0.2 % below 1 here), `R0/R = 1`. Three intruders: heavy, large, rough; light, small, smooth;
/// heavy, of the gas's size, rough. For the last the gas is Maxwellian and the pair's contact
/// value is the gas's `g2`, so the collision rate is the Maxwellian `nu01` at the measured
/// `T0/T`: `nu/nu01 = 1` within 3 standard errors plus 0.005 (Carnahan–Starling's `g2` at this
/// packing).
#[test]
fn elastic_intruder_reaches_equipartition() {
    let gas = Material::new(1.0, 1.0, 0.4).unwrap();
    for (m0, s0, q0, beta0, seed) in [
        (4.0, 1.5, 0.25, 1.0, 11),
        (0.3, 0.7, 0.6, -1.0, 12),
        (6.0, 1.0, 0.25, 1.0, 13),
    ] {
        let (n, n0) = (1000, 100);
        let it = intruders(&gas, m0, s0, q0, 1.0, beta0, n0);
        let mut cfg = config(gas, n, 0.05, seed, Some(it));
        cfg.r0 = 0.3;
        cfg.transient = 60.0;
        cfg.window = 500.0;
        let mut state = random_state(&cfg, 0).unwrap();
        for i in n - n0..n {
            state.vel[i] = state.vel[i].map(|x| x * 3f64.sqrt());
            state.spin[i] = state.spin[i].map(|x| x * 0.1);
        }
        let start = std::time::Instant::now();
        let (rec, ex) = dsmc::md::run_md_from_state(&cfg, 0, state, &Control::default()).unwrap();
        let recs = [rec];
        let mass = (n - n0) as f64 + m0 * n0 as f64;
        let want = (1.0 - m0 / mass) / (1.0 - 1.0 / mass);
        println!(
            "m0/m {m0}, sigma0/sigma {s0}, q0 {q0}, beta0 {beta0}: {} batches, {:.2} s, {:?}",
            recs[0].batches.len(),
            start.elapsed().as_secs_f64(),
            ex.intruders
        );
        let t0 = est(&recs, |b| b.intruder.map(|i| i.t0_over_t));
        assert_close("T0/T", t0, want, 3.0, 0.0);
        let r = est(&recs, |b| b.r);
        assert_close("gas R/T", r, 1.0 / (1.0 - 1.0 / mass), 3.0, 0.0);
        if beta0 > -1.0 {
            let r0 = est(&recs, |b| b.intruder.and_then(|i| i.r0_over_r));
            assert_close("R0/R", r0, 1.0, 3.0, 0.0);
        } else {
            assert!(
                recs[0]
                    .batches
                    .iter()
                    .all(|b| b.intruder.unwrap().r0_over_r.is_none())
            );
        }
        if s0 == 1.0 {
            let nu = est(&recs, |b| b.intruder.map(|i| i.nu_over_nu01));
            assert_close("nu/nu01", nu, 1.0, 3.0, 0.005);
        }
        // elastic: the intruder's own velocity cumulant is that of a Maxwellian
        let a20 = est(&recs, |b| b.intruder.map(|i| i.a20));
        assert_close("intruder a20", a20, 0.0, 3.0, 0.0);
    }
}

/// An intruder identical to the gas (eps = beta = 0.9, q = 0.4, half the spheres tagged as
/// intruders) measures the gas: T0/T = 1, R0/R = 1, D0 = D within 3 standard errors (D0 - D
/// from the paired batch differences), and collides at the gas's rate.
#[test]
fn identical_intruder_gives_the_gas_values() {
    let gas = Material::new(0.9, 0.9, 0.4).unwrap();
    let (n, n0) = (1500, 750);
    let it = Intruders {
        material: IntruderMaterial::identical(&gas),
        count: n0,
    };
    // a box of about 10 mean free paths: the HCS stays homogeneous
    let mut cfg = config(gas, n, 0.04, 21, Some(it));
    cfg.transient = 30.0;
    cfg.window = 800.0;
    let start = std::time::Instant::now();
    let rec = run_md(&cfg, 0, &Control::default()).unwrap();
    println!(
        "{} batches, {:.2} s, {} collisions",
        rec.batches.len(),
        start.elapsed().as_secs_f64(),
        rec.counters.collisions
    );
    let recs = [rec];
    let t0 = est(&recs, |b| b.intruder.map(|i| i.t0_over_t));
    assert_close("T0/T", t0, 1.0, 3.0, 0.0);
    let r0 = est(&recs, |b| b.intruder.and_then(|i| i.r0_over_r));
    assert_close("R0/R", r0, 1.0, 3.0, 0.0);
    let a11 = est(&recs, |b| Some(b.intruder?.a11? - b.a11?));
    assert_close("intruder a11 - gas a11", a11, 0.0, 3.0, 0.0);
    let dd = est(&recs, |b| Some(b.intruder?.d0_over_de? - b.d_over_de?));
    let d = est(&recs, |b| b.d_over_de);
    println!("D/D_E = {:.4} +- {:.4}", d.mean, d.stderr);
    assert_close("D0/D_E - D/D_E", dd, 0.0, 3.0, 0.0);
    // the intruders' collision rate over the Maxwellian one: the gas's own over the Enskog
    // frequency, which the MD meets to about 1 % at this density (Carnahan–Starling g2,
    // cumulants of a few per cent)
    let nu = est(&recs, |b| b.intruder.map(|i| i.nu_over_nu01));
    assert_close("nu/nu01", nu, 1.0, 3.0, 0.03);
}

/// Too many intruders and a size ratio the cell list cannot take are refused, naming the field,
/// by the MD's config and by the command line (exit 2, no result file).
#[test]
fn bad_intruder_input_names_the_field() {
    let gas = Material::new(0.9, 0.9, 0.4).unwrap();
    let field = |it: Intruders| {
        let cfg = MdConfig {
            intruder: Some(it),
            ..MdConfig::paper(gas, 1)
        };
        match cfg.validate() {
            Err(MdError::BadInput { field, allowed, .. }) => {
                println!("{field}: allowed {allowed}");
                field
            }
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(
        field(intruders(&gas, 2.0, 1.0, 0.4, 0.9, 0.9, 7999)),
        "intruder.count"
    );
    assert_eq!(
        field(intruders(&gas, 2.0, 1.0, 0.4, 0.9, 0.9, 0)),
        "intruder.count"
    );
    assert_eq!(
        field(intruders(&gas, 2.0, 10.0, 0.4, 0.9, 0.9, 80)),
        "intruder.size_ratio"
    );
    // the paper's scene takes sigma0/sigma = 2 (and 4), not 5
    let ok = |s: f64| {
        MdConfig {
            intruder: Some(intruders(&gas, 2.0, s, 0.4, 0.9, 0.9, 80)),
            ..MdConfig::paper(gas, 1)
        }
        .validate()
        .is_ok()
    };
    assert!(ok(0.01) && ok(2.0) && ok(4.0) && !ok(5.0));

    let dir = tempfile::tempdir().unwrap();
    for (flag, value, named) in [
        ("--intruder-size-ratio", "10", "intruder.size_ratio"),
        ("--intruders", "2000", "--intruders"),
    ] {
        let mut args = vec![
            "--method",
            "md",
            "--particles",
            "2000",
            "--intruder-mass-ratio",
            "2",
            "--collisions-per-particle",
            "10",
            "--out",
            "r.json",
            "--quiet",
            flag,
            value,
        ];
        if flag != "--intruder-size-ratio" {
            args.extend(["--intruder-size-ratio", "1"]);
        }
        let o = run_in(dir.path(), &args);
        println!("{flag} {value}: {}", stderr(&o));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(named), "{}", stderr(&o));
        assert!(!dir.path().join("r.json").exists());
    }
}

/// `dsmc compare`'s table gains the intruders' rows when either side measured them (the DSMC
/// side without them shows '—'), and a result without intruders gives the table as before.
#[test]
fn compare_table_shows_the_intruder_rows_when_present() {
    use serde_json::json;
    let gas = json!({ "measured": { "r": { "mean": 0.9, "stderr": 0.01 } }, "theory": {} });
    let plain = dsmc::compare::table(&gas, &gas);
    assert!(!plain.contains("T0_over_T") && plain.contains("| r |"));
    let md = json!({
        "measured": {
            "r": { "mean": 0.9, "stderr": 0.01 },
            "T0_over_T": { "mean": 1.05, "stderr": 0.01 },
            "D0_over_D": { "mean": 0.8, "stderr": 0.02 },
        },
        "theory": {},
    });
    let dsmc_side = json!({
        "measured": { "T0_over_T": { "mean": 1.04, "stderr": 0.005 } },
        "theory": { "T0_over_T_maxwell": 1.0481 },
    });
    let t = dsmc::compare::table(&gas, &md);
    println!("{t}");
    let row = |t: &str, q: &str| {
        t.lines()
            .find(|l| l.starts_with(&format!("| {q} |")))
            .map(String::from)
    };
    assert!(
        row(&t, "T0_over_T")
            .unwrap()
            .starts_with("| T0_over_T | — | 1.05000 ± 0.01000 |")
    );
    assert!(row(&t, "D0_over_D").is_some() && row(&t, "R0_over_R").is_none());
    let t = dsmc::compare::table(&dsmc_side, &md);
    println!("{t}");
    let r = row(&t, "T0_over_T").unwrap();
    assert!(
        r.contains("+0.01000") && r.contains("1.04810 (Maxwell)"),
        "{r}"
    );
}
