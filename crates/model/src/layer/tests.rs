use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Gradients, Tensor, TensorData};

use super::*;

fn inputs(n: usize, d: usize, device: &Device) -> Tensor<2> {
    let x: Vec<f32> = (0..n * d)
        .map(|i| ((i * 37 % 23) as f32 - 11.0) / 4.0)
        .collect();
    Tensor::from_data(TensorData::new(x, [n, d]), device)
}

/// What the layer replaces: burn's `Linear`, then the activation (fairl's fused tanh on flex).
fn reference(layer: &Linear, x: Tensor<2>, activation: LayerActivation) -> Tensor<2> {
    let z = layer.forward(x);
    match activation {
        LayerActivation::Identity => z,
        LayerActivation::Tanh => crate::activation::tanh(z),
        LayerActivation::Relu => burn::tensor::activation::relu(z),
    }
}

fn fused(layer: &Linear, x: Tensor<2>, activation: LayerActivation) -> Tensor<2> {
    let bias = layer.bias.as_ref().expect("a layer with a bias").val();
    dense(x, layer.weight.val(), bias, activation)
}

/// The gradient at `layer`'s bias.
fn bias_grad(layer: &Linear, grads: &Gradients) -> TensorData {
    let bias = layer.bias.as_ref().expect("a layer with a bias");
    bias.grad(grads)
        .expect("a gradient at the bias")
        .into_data()
}

const ACTIVATIONS: [LayerActivation; 3] = [
    LayerActivation::Identity,
    LayerActivation::Tanh,
    LayerActivation::Relu,
];

/// The same values as burn's Linear and activation, bit for bit on flex (the same products,
/// the same additions) and on ndarray.
#[test]
fn forward_equals_linear_and_activation() {
    for device in [Device::flex(), Device::ndarray()] {
        device.seed(7);
        let layer = LinearConfig::new(5, 9).init(&device);
        for activation in ACTIVATIONS {
            let x = inputs(33, 5, &device);
            let expected = reference(&layer, x.clone(), activation).into_data();
            fused(&layer, x, activation)
                .into_data()
                .assert_eq(&expected, true);
        }
    }
}

/// The gradients of the input, weight and bias equal those through burn's nodes, bit for bit,
/// when the layer is a hidden one (its input is another layer's output) and when it is not.
#[test]
fn gradients_equal_linear_and_activation() {
    for device in [Device::flex().autodiff(), Device::ndarray().autodiff()] {
        device.seed(11);
        let first = LinearConfig::new(4, 6).init(&device);
        let second = LinearConfig::new(6, 3).init(&device);
        let weights = Tensor::<2>::from_data(
            TensorData::new((0..21 * 3).map(|i| (i % 7) as f32 - 3.0).collect(), [21, 3]),
            &device,
        );
        for activation in ACTIVATIONS {
            let grads_of = |layer: &dyn Fn(&Linear, Tensor<2>, LayerActivation) -> Tensor<2>| {
                let x = inputs(21, 4, &device);
                let hidden = layer(&first, x, LayerActivation::Tanh);
                let loss = (layer(&second, hidden, activation) * weights.clone()).sum();
                let grads = loss.backward();
                let bias = |l: &Linear| l.bias.as_ref().unwrap().grad(&grads).unwrap();
                [
                    first.weight.grad(&grads).unwrap(),
                    bias(&first).unsqueeze(),
                    second.weight.grad(&grads).unwrap(),
                    bias(&second).unsqueeze(),
                ]
                .map(|g| g.into_data())
            };
            let expected = grads_of(&reference);
            for (got, expected) in grads_of(&fused).iter().zip(&expected) {
                got.assert_eq(expected, true);
            }
        }
    }
}

/// The input's gradient when the input itself is tracked.
#[test]
fn input_gradient_equals_linear_and_activation() {
    let device = Device::flex().autodiff();
    device.seed(5);
    let layer = LinearConfig::new(3, 4).init(&device);
    for activation in ACTIVATIONS {
        let grad_of = |f: &dyn Fn(&Linear, Tensor<2>, LayerActivation) -> Tensor<2>| {
            let x = inputs(8, 3, &device).require_grad();
            let loss = f(&layer, x.clone(), activation).sum();
            x.grad(&loss.backward()).unwrap().into_data()
        };
        grad_of(&fused).assert_eq(&grad_of(&reference), true);
    }
}

/// NaN in the input stays NaN in the output, as in burn's relu and tanh.
#[test]
fn nan_propagates() {
    let device = Device::flex();
    let layer = LinearConfig::new(2, 3).init(&device);
    for activation in ACTIVATIONS {
        let x = Tensor::<2>::from_floats([[f32::NAN, 1.0]], &device);
        let y = fused(&layer, x, activation)
            .into_data()
            .to_vec::<f32>()
            .unwrap();
        assert!(y.iter().all(|v| v.is_nan()), "{activation:?}: {y:?}");
    }
}

/// A layer as large as the 80 x 80 benchmark's ([2000, 64] by [64, 64], above the size from
/// which the products run on every thread), and a transposed (strided) input: the same bits.
#[test]
fn large_and_strided_layers_equal_linear_and_activation() {
    let device = Device::flex().autodiff();
    device.seed(13);
    let layer = LinearConfig::new(64, 64).init(&device);
    let transposed = inputs(64, 2000, &device).transpose();
    for x in [inputs(2000, 64, &device), transposed] {
        for activation in ACTIVATIONS {
            let run = |f: &dyn Fn(&Linear, Tensor<2>, LayerActivation) -> Tensor<2>| {
                let x = x.clone().require_grad();
                let y = f(&layer, x.clone(), activation);
                let grads = (y.clone() * y.clone()).sum().backward();
                [
                    y.into_data(),
                    x.grad(&grads).unwrap().into_data(),
                    layer.weight.grad(&grads).unwrap().into_data(),
                    bias_grad(&layer, &grads),
                ]
            };
            let expected = run(&reference);
            for (got, expected) in run(&fused).iter().zip(&expected) {
                got.assert_eq(expected, true);
            }
        }
    }
}

/// The large layer's output and gradients on pools of 1, 2 and 3 threads: the products split
/// their rows over the threads, and the bits do not depend on how many there are.
#[test]
fn thread_count_does_not_change_the_bits() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let device = Device::flex().autodiff();
            device.seed(17);
            let first = LinearConfig::new(4, 64).init(&device);
            let second = LinearConfig::new(64, 64).init(&device);
            let x = inputs(1999, 4, &device);
            let hidden = fused(&first, x, LayerActivation::Tanh);
            let y = fused(&second, hidden, LayerActivation::Relu);
            let grads = (y.clone() * y.clone()).sum().backward();
            [
                y.into_data(),
                first.weight.grad(&grads).unwrap().into_data(),
                second.weight.grad(&grads).unwrap().into_data(),
                bias_grad(&second, &grads),
            ]
        })
    };
    let one = run(1);
    for threads in [2, 3] {
        for (got, expected) in run(threads).iter().zip(&one) {
            got.assert_eq(expected, true);
        }
    }
}

/// The member blocks of `dense_blocks` are `dense` on each block with that member's weight and
/// bias, bit for bit, forward and backward, on flex (one output buffer) and on ndarray (the ops
/// of each block joined).
#[test]
fn blocks_equal_each_members_layer() {
    for device in [Device::flex().autodiff(), Device::ndarray().autodiff()] {
        device.seed(19);
        let layers: Vec<Linear> = (0..3)
            .map(|_| LinearConfig::new(5, 7).init(&device))
            .collect();
        let blocks = [4, 1, 9];
        for activation in ACTIVATIONS {
            let x = inputs(14, 5, &device).require_grad();
            let weight = Tensor::stack(layers.iter().map(|l| l.weight.val()).collect(), 0);
            let bias = Tensor::stack(
                layers
                    .iter()
                    .map(|l| l.bias.as_ref().unwrap().val())
                    .collect(),
                0,
            );
            let y = dense_blocks(x.clone(), weight, bias, &blocks, activation);
            let grads = (y.clone() * y.clone()).sum().backward();
            let mut at = 0;
            let mut expected = Vec::new();
            for (layer, &len) in layers.iter().zip(&blocks) {
                let part = inputs(14, 5, &device).narrow(0, at, len).require_grad();
                let y = fused(layer, part.clone(), activation);
                let g = (y.clone() * y.clone()).sum().backward();
                expected.push([
                    y.into_data(),
                    part.grad(&g).unwrap().into_data(),
                    layer.weight.grad(&g).unwrap().into_data(),
                    bias_grad(layer, &g),
                ]);
                at += len;
            }
            let mut at = 0;
            for (m, &len) in blocks.iter().enumerate() {
                y.clone()
                    .narrow(0, at, len)
                    .into_data()
                    .assert_eq(&expected[m][0], true);
                let dx = x.grad(&grads).unwrap().narrow(0, at, len).into_data();
                dx.assert_eq(&expected[m][1], true);
                at += len;
            }
            // The stacked weight and bias are leaves of their own: their gradients reach the
            // members' layers through the stack.
            for (m, layer) in layers.iter().enumerate() {
                layer
                    .weight
                    .grad(&grads)
                    .unwrap()
                    .into_data()
                    .assert_eq(&expected[m][2], true);
                bias_grad(layer, &grads).assert_eq(&expected[m][3], true);
            }
        }
    }
}
