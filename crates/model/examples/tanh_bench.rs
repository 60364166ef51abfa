//! Forward + backward time of burn's tanh against `fairl_model::activation::tanh` on flex:
//!
//! ```text
//! cargo run --release -p fairl-model --example tanh_bench
//! ```
use std::time::Instant;

use burn::tensor::{Device, Distribution, Tensor};

/// Median milliseconds of `f` (forward, then backward of the sum) over 61 runs after a warm-up.
fn time(x: &Tensor<2>, f: impl Fn(Tensor<2>) -> Tensor<2>) -> f64 {
    let mut times: Vec<f64> = (0..62)
        .map(|_| {
            let started = Instant::now();
            let _ = f(x.clone()).sum().backward();
            started.elapsed().as_secs_f64()
        })
        .skip(1)
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2] * 1e3
}

fn main() {
    let device = Device::flex().autodiff();
    for rows in [2_000, 20_000] {
        let x =
            Tensor::<2>::random([rows, 64], Distribution::Normal(0.0, 1.0), &device).require_grad();
        let burn = time(&x, |x| x.tanh());
        let fused = time(&x, fairl_model::activation::tanh);
        println!("[{rows}, 64]: burn tanh {burn:.3} ms, fused tanh {fused:.3} ms");
    }
}
