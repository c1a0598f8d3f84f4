use dsmc::theory::*;
#[test]
fn scratch() {
    for r in [0.5, 1.0, 2.0] {
    let c = Coefficients{r, ..Default::default()};
    println!("r={r} zeta engine {:?} closed {:?}", sonine::zeta_star_engine(1.0,1.0,0.4,&c), closed::zeta_star(1.0,1.0,0.4,&c));
    println!("r={r} zeta engine {:?} closed {:?}", sonine::zeta_star_engine(0.9,0.5,0.4,&c), closed::zeta_star(0.9,0.5,0.4,&c));
    }
}
