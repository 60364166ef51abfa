//! The GPU path run, not only compiled: the same small config trained on flex (CPU) and on wgpu
//! gives the same rewards within a stated tolerance, and the fallbacks of the fused tanh and the
//! fused dense layer (the generic graphs wgpu takes, as the fused kernels are flex's) agree with
//! flex's kernels.
//!
//! Built only with `--features wgpu`; CI runs it on Mesa's software Vulkan driver (lavapipe):
//!
//!     CARGO_TARGET_DIR=target/wgpu cargo test --release -p fairl-trainer --features wgpu --test wgpu_parity
#![cfg(feature = "wgpu")]

mod common;

use common::{read, train, write_config};

/// A tanh MLP (the fused activation on flex, its fallback on wgpu), full batch, no early
/// stopping, few epochs: differences come from float32 reduction orders alone.
const CONFIG: &str = r#"
[data.generate]
env = "objectworld"
grid = 6
objects = 6
trajectories = 10
length = 6
seed = 4

[model]
kind = "mlp"
hidden = [16, 16]
activation = "tanh"

[irl]
backup = "logsumexp"

[train]
batch_size = "all"
epochs = 20
learning_rate = 0.01
validation_fraction = 0.0
write_q = false
seed = 1

[train.early_stopping]
patience = 0

[backend]
threads = 1
"#;

/// Largest difference allowed between a flex and a wgpu reward, relative to the reward's range:
/// both start from the same parameters (drawn on the CPU), and float32 sums in another order
/// differ by about 1e-7 relative per op; measured on lavapipe: 6.4e-6 on a range of 4.0 after
/// 20 Adam steps, so 1e-4 leaves a margin of 60.
const TOLERANCE: f64 = 1e-4;

fn rewards(text: &str) -> Vec<f64> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn flex_and_wgpu_learn_the_same_reward() {
    let tmp = tempfile::tempdir().unwrap();
    let config = write_config(tmp.path(), CONFIG);
    let (flex, wgpu) = (tmp.path().join("flex"), tmp.path().join("wgpu"));
    let a = train(&config, &flex, &["backend.device=flex"]);
    let b = train(&config, &wgpu, &["backend.device=wgpu"]);
    assert_eq!(a.epochs, b.epochs);
    let (ra, rb) = (
        rewards(&read(&flex.join("reward.csv"))),
        rewards(&read(&wgpu.join("reward.csv"))),
    );
    assert_eq!(ra.len(), rb.len());
    let range =
        ra.iter().cloned().fold(f64::MIN, f64::max) - ra.iter().cloned().fold(f64::MAX, f64::min);
    assert!(range > 0.0, "flex learned a constant reward");
    let worst = ra
        .iter()
        .zip(&rb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    eprintln!("largest flex/wgpu reward difference {worst:.3e} (range {range:.3})");
    assert!(
        worst <= TOLERANCE * range,
        "flex and wgpu rewards differ by {worst} (range {range})"
    );
    assert!(
        (a.valid_nll - b.valid_nll).abs() <= 1e-3 * a.valid_nll.abs().max(1.0)
            || (a.valid_nll.is_nan() && b.valid_nll.is_nan())
    );
}

#[test]
fn the_tanh_fallback_on_wgpu_matches_flex_forward_and_backward() {
    use fairl_trainer::fairl_model::activation::tanh;
    use fairl_trainer::fairl_model::burn::tensor::{Device, DeviceKind, Tensor, TensorData};
    let values: Vec<f32> = (0..64).map(|i| (i as f32 - 32.0) / 8.0).collect();
    let run = |device: Device| {
        let device = device.autodiff();
        let x = Tensor::<1>::from_data(TensorData::new(values.clone(), [values.len()]), &device)
            .require_grad();
        let y = tanh(x.clone());
        let grads = (y.clone() * y.clone()).sum().backward();
        let dx = x.grad(&grads).expect("x has a gradient");
        let y: Vec<f32> = y.into_data().try_to_vec::<f32>().unwrap();
        let dx: Vec<f32> = dx.into_data().try_to_vec::<f32>().unwrap();
        (y, dx)
    };
    let (y_flex, dx_flex) = run(Device::flex());
    let (y_wgpu, dx_wgpu) = run(Device::wgpu(DeviceKind::DefaultDevice));
    for i in 0..values.len() {
        let exact = values[i].tanh();
        assert!(
            (y_wgpu[i] - exact).abs() < 1e-5,
            "wgpu tanh at {}",
            values[i]
        );
        assert!(
            (y_flex[i] - y_wgpu[i]).abs() < 1e-5,
            "tanh at {}",
            values[i]
        );
        assert!(
            (dx_flex[i] - dx_wgpu[i]).abs() < 1e-5,
            "d tanh at {}",
            values[i]
        );
    }
}

/// The fused dense layer (`fairl_model::layer`), whose wgpu path is the generic fallback (a
/// matmul, a broadcast add and the backend's activation), gives the output and the gradients of
/// input, weight and bias that flex's own kernel gives, for every activation.
#[test]
fn the_dense_layer_fallback_on_wgpu_matches_flex_forward_and_backward() {
    use fairl_trainer::fairl_model::burn::tensor::{Device, DeviceKind, Tensor, TensorData};
    use fairl_trainer::fairl_model::layer::{dense, LayerActivation};
    let (n, d_in, d_out) = (37, 5, 7);
    let values = |len: usize, scale: f32| -> Vec<f32> {
        (0..len)
            .map(|i| ((i * 37 % 23) as f32 - 11.0) * scale)
            .collect()
    };
    for activation in [
        LayerActivation::Identity,
        LayerActivation::Tanh,
        LayerActivation::Relu,
    ] {
        let run = |device: Device| {
            let device = device.autodiff();
            let tensor = |v: Vec<f32>, shape: [usize; 2]| {
                Tensor::<2>::from_data(TensorData::new(v, shape), &device).require_grad()
            };
            let x = tensor(values(n * d_in, 0.1), [n, d_in]);
            let w = tensor(values(d_in * d_out, 0.05), [d_in, d_out]);
            let b = Tensor::<1>::from_data(TensorData::new(values(d_out, 0.02), [d_out]), &device)
                .require_grad();
            let y = dense(x.clone(), w.clone(), b.clone(), activation);
            let grads = (y.clone() * y.clone()).sum().backward();
            let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap();
            [
                host(y),
                host(x.grad(&grads).expect("x has a gradient")),
                host(w.grad(&grads).expect("w has a gradient")),
                host(b.grad(&grads).expect("b has a gradient").unsqueeze()),
            ]
        };
        let flex = run(Device::flex());
        let wgpu = run(Device::wgpu(DeviceKind::DefaultDevice));
        for (what, (f, g)) in ["y", "dx", "dw", "db"].iter().zip(flex.iter().zip(&wgpu)) {
            assert_eq!(f.len(), g.len());
            for (a, b) in f.iter().zip(g) {
                assert!(
                    (a - b).abs() <= 1e-4 * (1.0 + a.abs()),
                    "{activation:?} {what}: flex {a}, wgpu {b}"
                );
            }
        }
    }
}

/// `Factorisation::Fused` on wgpu takes the op recurrence (the fused ops are the CPU backends'),
/// and its factor, extra row, back substitution and their gradient at the matrix match flex's
/// fused op in f32.
#[test]
fn the_fused_factorisation_falls_back_on_wgpu_and_matches_flex() {
    use fairl_trainer::fairl_model::burn::tensor::{DType, Device, DeviceKind, Tensor, TensorData};
    use fairl_trainer::fairl_model::vr::cholesky::{
        cholesky_augmented_by, solve_lower_transposed_by, Factorisation,
    };
    let m = 6;
    // [A; b'] with A = G G' / m + 0.5 I.
    let g: Vec<f32> = (0..m * m)
        .map(|i| ((i * 37 % 23) as f32 - 11.0) / 11.0)
        .collect();
    let mut a = vec![0.0f32; (m + 1) * m];
    for i in 0..m {
        for j in 0..m {
            let dot: f32 = (0..m).map(|k| g[i * m + k] * g[j * m + k]).sum();
            a[i * m + j] = dot / m as f32 + if i == j { 0.5 } else { 0.0 };
        }
        a[m * m + i] = (i as f32 - 2.5) / 3.0;
    }
    let run = |device: Device| {
        let device = device.autodiff();
        let x = Tensor::<2>::from_data(
            TensorData::new(a.clone(), [m + 1, m]),
            (&device, DType::F32),
        )
        .require_grad();
        let f = cholesky_augmented_by(x.clone(), 1e-6, Factorisation::Fused);
        let extra = f.extra.expect("the extra row");
        let z =
            solve_lower_transposed_by(&f.lower, extra.clone().transpose(), Factorisation::Fused);
        let loss = f.lower.clone().sum()
            + extra.clone().square().sum()
            + z.clone().sum()
            + f.diag.clone().log().sum();
        let grads = loss.backward();
        let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().unwrap();
        [
            host(f.lower),
            host(extra),
            host(z),
            host(x.grad(&grads).expect("a gradient at the matrix")),
        ]
    };
    let flex = run(Device::flex());
    let wgpu = run(Device::wgpu(DeviceKind::DefaultDevice));
    for (what, (f, g)) in ["L", "extra", "z", "da"].iter().zip(flex.iter().zip(&wgpu)) {
        assert_eq!(f.len(), g.len());
        for (a, b) in f.iter().zip(g) {
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + a.abs()),
                "{what}: flex {a}, wgpu {b}"
            );
        }
    }
}
