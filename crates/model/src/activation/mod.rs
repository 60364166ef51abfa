//! tanh for the VR networks as a burn backend extension: one fused pass forward, one backward.
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! let x = Tensor::<2>::from_floats([[-1.0, 0.0, 2.0]], &Device::flex());
//! let y = fairl_model::activation::tanh(x);
//! ```
//!
//! Why not `burn::tensor::activation::tanh`: burn-flex evaluates it with one scalar libm call per
//! element, and burn's autodiff keeps the input and evaluates tanh again in the backward pass. On
//! the 80 x 80 objectworld step (`fairl bench --kind step`) those two passes were 60% of the time.
//! Here flex computes tanh with a rational approximation the compiler vectorises (`flex.rs`), and
//! the backward pass reads the saved output, grad (1 - y^2) (`autodiff.rs`). The other backends
//! keep their own tanh and get the same backward from the default bodies below, so every device
//! runs the same graph.

// NdArray is deprecated in burn but still selectable with `[backend] device = "ndarray"`.
#![allow(deprecated)]

mod autodiff;
mod flex;

pub(crate) use flex::{slope_in_place, tanh_in_place, with_output_slope};

use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Dispatch};
use burn::tensor::Tensor;

/// tanh and its gradient from the output, implemented per backend.
#[backend_extension(
    Flex,
    NdArray,
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    Autodiff
)]
pub trait TanhOps: Backend {
    /// Elementwise tanh.
    fn fused_tanh(x: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::float_tanh(x)
    }

    /// The gradient through `y = tanh(x)` from its output: `grad (1 - y^2)`, elementwise.
    fn fused_tanh_backward(y: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        tanh_backward_by_ops::<Self>(y, grad)
    }
}

/// `grad (1 - y^2)` from the backend's own elementwise ops.
pub(crate) fn tanh_backward_by_ops<B: Backend>(
    y: FloatTensor<B>,
    grad: FloatTensor<B>,
) -> FloatTensor<B> {
    let y2 = B::float_mul(y.clone(), y);
    let slope = B::float_add_scalar(B::float_neg(y2), 1f32.into());
    B::float_mul(grad, slope)
}

impl TanhOps for burn::backend::NdArray {}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
impl TanhOps for burn::backend::Cube {}

/// Elementwise tanh of a tensor on any device, differentiable where the tensor is.
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as TanhOps>::fused_tanh(x.into_dispatch()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn inputs() -> Vec<f32> {
        let mut xs: Vec<f32> = (-200_000..=200_000).map(|i| i as f32 / 10_000.0).collect();
        xs.extend([
            0.0,
            -0.0,
            1e-6,
            -1e-6,
            3e-4,
            1e-30,
            7.9,
            8.0,
            50.0,
            -50.0,
            f32::MAX,
        ]);
        xs
    }

    fn eval(device: &Device, xs: &[f32]) -> Vec<f32> {
        let x = Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [xs.len()]), device);
        tanh(x).into_data().to_vec::<f32>().unwrap()
    }

    /// Within 4e-7 of tanh on a 1e-4 grid over [-20, 20] (the worst, 3.5e-7, is near 6) and
    /// within 1e-6 relative near 0, on both CPU backends.
    #[test]
    fn tanh_matches_libm() {
        let xs = inputs();
        for device in [Device::flex(), Device::ndarray()] {
            for (x, y) in xs.iter().zip(eval(&device, &xs)) {
                let exact = (*x as f64).tanh();
                let err = (y as f64 - exact).abs();
                assert!(err <= 4e-7, "{device:?}: tanh({x}) = {y}, expected {exact}");
                if x.abs() < 1e-3 && *x != 0.0 {
                    assert!(err / exact.abs() < 1e-6, "tanh({x}) = {y} loses precision");
                }
            }
        }
    }

    /// NaN stays NaN, and the odd symmetry is exact.
    #[test]
    fn tanh_is_odd_and_keeps_nan() {
        let device = Device::flex();
        let xs = inputs();
        let neg: Vec<f32> = xs.iter().map(|x| -x).collect();
        for (a, b) in eval(&device, &xs).iter().zip(eval(&device, &neg)) {
            assert_eq!(*a, -b);
        }
        assert!(eval(&device, &[f32::NAN])[0].is_nan());
    }

    /// An input that is still in use is not overwritten (the fast path is in place).
    #[test]
    fn tanh_leaves_a_shared_input_alone() {
        let device = Device::flex();
        let x = Tensor::<1>::from_floats([0.5, -1.0, 2.0], &device);
        let before = x.clone().into_data();
        let _ = tanh(x.clone());
        x.into_data().assert_eq(&before, true);
    }

    /// A strided (transposed) input gives the tanh of each element where it stands.
    #[test]
    fn tanh_of_a_transposed_view() {
        let device = Device::flex();
        let x = Tensor::<2>::from_floats([[0.5, -1.0, 2.0], [3.0, -0.25, 0.0]], &device);
        let expected = x.clone().transpose().tanh().into_data();
        tanh(x.transpose())
            .into_data()
            .assert_approx_eq::<f32>(&expected, burn::tensor::Tolerance::absolute(2e-7));
    }

    /// The gradient equals the one of burn's tanh, on flex and on ndarray.
    #[test]
    fn gradient_matches_burn_tanh() {
        for device in [Device::flex().autodiff(), Device::ndarray().autodiff()] {
            let data = TensorData::new(vec![-3.0f32, -0.7, 0.0, 0.2, 1.5, 9.0], [2, 3]);
            let weights = Tensor::<2>::from_floats([[1.0, -2.0, 0.5], [3.0, 0.25, -1.0]], &device);
            let grad_of = |f: &dyn Fn(Tensor<2>) -> Tensor<2>| {
                let x = Tensor::<2>::from_data(data.clone(), &device).require_grad();
                let loss = (f(x.clone()) * weights.clone()).sum();
                x.grad(&loss.backward()).unwrap()
            };
            let ours = grad_of(&|x| tanh(x));
            let burns = grad_of(&|x| x.tanh());
            ours.into_data().assert_approx_eq::<f32>(
                &burns.into_data(),
                burn::tensor::Tolerance::absolute(1e-6),
            );
        }
    }

    /// Through two layers, so the saved output meets a gradient that is not all ones.
    #[test]
    fn second_layer_gradient_matches_finite_differences() {
        let device = Device::flex().autodiff();
        let base = [0.3f32, -1.2, 0.8, 2.0];
        let f = |xs: &[f32], device: &Device| -> (Tensor<1>, Tensor<1>) {
            let x =
                Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [4]), device).require_grad();
            (x.clone(), tanh(tanh(x).mul_scalar(1.7)).sum())
        };
        let (x, loss) = f(&base, &device);
        let grad = x
            .grad(&loss.backward())
            .unwrap()
            .into_data()
            .to_vec::<f32>()
            .unwrap();
        let h = 1e-3f32;
        for i in 0..base.len() {
            let mut up = base;
            let mut down = base;
            up[i] += h;
            down[i] -= h;
            let value = |xs: &[f32]| f(xs, &device.clone()).1.into_scalar::<f32>();
            let numeric = (value(&up) - value(&down)) / (2.0 * h);
            assert!(
                (grad[i] - numeric).abs() < 2e-3,
                "d/dx{i}: {} vs {numeric}",
                grad[i]
            );
        }
    }
}
