//! Forward + backward time of tanh computed directly vs as 2 sigmoid(2x) - 1 on burn-flex.
use std::time::Instant;

use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Distribution, Tensor};

fn main() {
    let dev = Device::flex().autodiff();
    let x = Tensor::<2>::random([9025, 64], Distribution::Normal(0.0, 1.0), &dev).require_grad();
    let mut direct = Vec::new();
    let mut via_sigmoid = Vec::new();
    for _ in 0..60 {
        let t = Instant::now();
        let y = x.clone().tanh().sum();
        let _ = y.backward();
        direct.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let y = (sigmoid(x.clone().mul_scalar(2.0))
            .mul_scalar(2.0)
            .sub_scalar(1.0))
        .sum();
        let _ = y.backward();
        via_sigmoid.push(t.elapsed().as_secs_f64());
    }
    direct.sort_by(f64::total_cmp);
    via_sigmoid.sort_by(f64::total_cmp);
    println!("tanh direct      {:.3} ms", direct[30] * 1e3);
    println!("2 sigmoid(2x)-1  {:.3} ms", via_sigmoid[30] * 1e3);
    let a = x
        .clone()
        .tanh()
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    let b = (sigmoid(x.clone().mul_scalar(2.0))
        .mul_scalar(2.0)
        .sub_scalar(1.0))
    .into_data()
    .try_into_vec_as::<f32>()
    .unwrap();
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0f32, f32::max);
    println!("largest difference {worst:e}");
}
