//! The intruder's theory block (`theory::intruder::intruder_block`): its keys, `null` with a
//! reason for what is not defined (never NaN), and the identical intruder's values.

use dsmc::model::{IntruderMaterial, IntruderNoise, Material};
use dsmc::theory::TheoryMode;
use dsmc::theory::intruder::intruder_block;
use serde_json::Value;

const KEYS: [&str; 10] = [
    "T0_over_T_maxwell",
    "R0_over_R_maxwell",
    "r0_maxwell",
    "R0_over_T_maxwell",
    "D0_over_D_sonine",
    "D0_over_D_galerkin",
    "D0_over_D_galerkin_by_order",
    "D0_over_D_galerkin_truncation",
    "intruder_mimicry_mass_ratio",
    "nu01_over_nu_maxwell",
];

/// Every key is present with a formula; a `null` has its reason under `missing`; no number in
/// the block is NaN or infinite (serde_json cannot hold them: a NaN would have become `null`
/// without a reason, which is what is checked).
fn check_shape(b: &Value) {
    let formulas = b["formulas"].as_object().expect("formulas");
    let missing = b["missing"].as_object().expect("missing");
    for k in KEYS {
        assert!(b.get(k).is_some(), "{k} absent: {b}");
        assert!(formulas.contains_key(k), "{k} has no formula");
        if b[k].is_null() {
            assert!(missing.contains_key(k), "{k} is null without a reason: {b}");
        }
    }
}

fn gas(eps: f64, beta: f64) -> Material {
    Material::new(eps, beta, 0.4).unwrap()
}

#[test]
fn identical_intruder_block_is_the_gas() {
    for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
        let g = gas(0.9, 0.9);
        let im = IntruderMaterial::identical(&g);
        let b = intruder_block(mode, 0.9, 0.9, 0.4, &im, IntruderNoise::EqualPower, None);
        check_shape(&b);
        for k in [
            "T0_over_T_maxwell",
            "R0_over_R_maxwell",
            "D0_over_D_sonine",
            "D0_over_D_galerkin",
            "nu01_over_nu_maxwell",
            "intruder_mimicry_mass_ratio",
        ] {
            let v = b[k].as_f64().unwrap_or_else(|| panic!("{k}: {b}"));
            assert!((v - 1.0).abs() < 1e-12, "{mode:?} {k} = {v}");
        }
        assert_eq!(b["intruder_near_critical"], Value::Bool(false));
        let by_order = b["D0_over_D_galerkin_by_order"].as_array().unwrap();
        assert_eq!(by_order.len(), 4, "rough: orders 0..=3");
        for v in by_order {
            assert!((v.as_f64().unwrap() - 1.0).abs() < 1e-12, "{b}");
        }
        assert!(b["D0_over_D_galerkin_truncation"].as_f64().unwrap() < 1e-12);
    }
}

/// The paper's gas point (eps = beta = 0.9, q = 0.4), size ratio 1, m0/m from 0.01 to 100: the
/// Galerkin D0/D is finite and positive at every mass, its truncation estimate is stated, and
/// for the masses that are not near critical the Galerkin and first-Sonine values agree to
/// within 5 % (they differ by the non-Maxwellian correction of the intruder's velocity
/// distribution, a few per cent as for self-diffusion: PHYSICS.md).
#[test]
fn paper_point_mass_sweep() {
    let g = gas(0.9, 0.9);
    for m0 in [0.01, 0.1, 0.5, 1.0, 2.0, 10.0, 100.0] {
        let im = IntruderMaterial::new(&g, m0, 1.0, 0.4, 0.9, 0.9).unwrap();
        let b = intruder_block(
            TheoryMode::Hcs,
            0.9,
            0.9,
            0.4,
            &im,
            IntruderNoise::None,
            None,
        );
        check_shape(&b);
        let gal = b["D0_over_D_galerkin"].as_f64().unwrap();
        let son = b["D0_over_D_sonine"].as_f64().unwrap();
        let trunc = b["D0_over_D_galerkin_truncation"].as_f64().unwrap();
        assert!(gal > 0.0 && trunc.is_finite(), "{m0}: {b}");
        if b["intruder_near_critical"] == Value::Bool(false) {
            assert!((gal / son - 1.0).abs() < 0.05, "{m0}: {gal} vs {son}");
        }
    }
}

/// A smooth intruder has no `R0`: `R0_over_R_maxwell`, `R0_over_T_maxwell` and `r0_maxwell`
/// are `null` with the reason; `T0/T` is a number. A rough intruder in a smooth gas has no
/// temperatures at all, a bad input nothing but reasons; neither panics.
#[test]
fn undefined_values_are_null_with_a_reason() {
    let g = gas(0.9, 0.9);
    let smooth = IntruderMaterial::new(&g, 3.0, 2.0, 0.4, 0.8, -1.0).unwrap();
    let b = intruder_block(
        TheoryMode::Hcs,
        0.9,
        0.9,
        0.4,
        &smooth,
        IntruderNoise::None,
        None,
    );
    check_shape(&b);
    assert!(b["T0_over_T_maxwell"].as_f64().is_some(), "{b}");
    for k in ["R0_over_R_maxwell", "R0_over_T_maxwell", "r0_maxwell"] {
        assert!(b[k].is_null() && b["missing"][k].is_string(), "{k}: {b}");
    }
    let rough = IntruderMaterial::new(&gas(0.9, -1.0), 3.0, 2.0, 0.4, 0.8, 0.5).unwrap();
    let b = intruder_block(
        TheoryMode::Hcs,
        0.9,
        -1.0,
        0.4,
        &rough,
        IntruderNoise::None,
        None,
    );
    check_shape(&b);
    assert!(b["T0_over_T_maxwell"].is_null(), "{b}");
    let bad = IntruderMaterial {
        mass_ratio: f64::NAN,
        ..rough
    };
    let b = intruder_block(
        TheoryMode::Thermostat,
        0.9,
        0.9,
        0.4,
        &bad,
        IntruderNoise::None,
        None,
    );
    check_shape(&b);
    assert!(b["D0_over_D_sonine"].is_null(), "{b}");
}

/// The heavy, weakly coupled intruder is flagged (PHYSICS.md: `m0/m >= 4` at `beta = 0`).
#[test]
fn near_critical_is_flagged_in_the_block() {
    let g = gas(0.9, 0.0);
    let im = IntruderMaterial::new(&g, 4.0, 1.0, 0.4, 0.9, 0.0).unwrap();
    let b = intruder_block(
        TheoryMode::Hcs,
        0.9,
        0.0,
        0.4,
        &im,
        IntruderNoise::None,
        None,
    );
    check_shape(&b);
    assert_eq!(b["intruder_near_critical"], Value::Bool(true), "{b}");
    assert!(b["intruder_near_critical_reason"].is_string());
    assert!(b["R0_over_T_maxwell"].as_f64().unwrap() > 100.0);
}
