use dsmc::theory::*;
#[test]
fn scratch() {
    let t = std::time::Instant::now();
    let b = block(TheoryMode::Hcs, 0.9, 0.5, 0.4, None);
    println!("first {:?}", t.elapsed());
    println!("{}", serde_json::to_string_pretty(&b).unwrap());
    println!("{}", serde_json::to_string_pretty(&block(TheoryMode::Hcs, 0.7, -1.0, 0.4, None)).unwrap());
    let eps: Vec<f64> = (0..50).map(|i| i as f64 / 49.0).collect();
    let beta: Vec<f64> = (0..50).map(|i| -1.0 + 2.0 * i as f64 / 49.0).collect();
    for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
        let t = std::time::Instant::now();
        let g = grid(mode, &eps, &beta, 0.4);
        println!("grid {mode} {:?} {}", t.elapsed(), g.len());
    }
}
