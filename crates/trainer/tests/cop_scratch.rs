// Temporary timing experiment (removed before hand-off).
use burn::tensor::{activation, Device, Tensor, TensorData};
use std::time::Instant;

#[test]
fn tanh_speed() {
    let dev = Device::flex().autodiff();
    let n = 1000 * 175;
    let data: Vec<f32> = (0..n)
        .map(|i| ((i * 7919 % 1000) as f32 / 250.0) - 2.0)
        .collect();
    for name in ["tanh", "sigmoid", "exp", "relu"] {
        let t0 = Instant::now();
        for _ in 0..200 {
            let x = Tensor::<2>::from_data(TensorData::new(data.clone(), [1000, 175]), &dev)
                .require_grad();
            let y = match name {
                "tanh" => activation::tanh(x.clone()),
                "sigmoid" => activation::sigmoid(x.clone().mul_scalar(2.0))
                    .mul_scalar(2.0)
                    .sub_scalar(1.0),
                "exp" => x.clone().exp(),
                _ => activation::relu(x.clone()),
            };
            let g = y.sum().backward();
            let _ = x.grad(&g);
        }
        println!(
            "{name}: {:.3} ms per fwd+bwd of 175k",
            t0.elapsed().as_secs_f64() * 1000.0 / 200.0
        );
    }
}
