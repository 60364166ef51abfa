//! A dense layer with its activation, `act(x W + b)`, as one backend extension op: one autodiff
//! node per layer instead of three (matmul, bias add, activation), and on flex one pass for the
//! bias and the activation over the product, in place.
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use fairl_model::layer::{dense, LayerActivation};
//! let device = Device::flex();
//! let x = Tensor::<2>::from_floats([[1.0, -2.0]], &device);
//! let w = Tensor::<2>::from_floats([[0.5, 1.0, 0.0], [0.25, 0.0, 1.0]], &device);
//! let b = Tensor::<1>::from_floats([0.0, 0.5, -1.0], &device);
//! let y = dense(x, w, b, LayerActivation::Tanh); // [1, 3]
//! ```
//!
//! Why: burn's `Linear` on the runtime `Dispatch` device is a matmul and a broadcast add, each a
//! node of the autodiff graph with its own output, and the activation a third. On the 80 x 80
//! objectworld step (`fairl bench --kind step`) the network is most of the time, and these
//! intermediate tensors and nodes were a share of it. The backward pass needs only the layer's
//! input, its weight and its output (every supported activation's slope is a function of its
//! output), so the node keeps those three. The products, the bias reduction and the slopes are
//! the ones burn computes, with the same operands in the same order, so the results are the same
//! to the bit (tested on flex and ndarray).

// NdArray is deprecated in burn but still selectable with `[backend] device = "ndarray"`.
#![allow(deprecated)]

mod autodiff;
mod blocks;
mod flex;

use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Dispatch, TensorMetadata};
use burn::tensor::{Shape, Tensor};

/// The activations a fused layer applies; each has a slope that its output determines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerActivation {
    /// y = z: the output layer.
    Identity,
    /// y = tanh z, slope 1 - y^2.
    Tanh,
    /// y = max(z, 0), slope 1 where y > 0, else 0.
    Relu,
}

/// A dense layer and its activation, implemented per backend.
#[backend_extension(
    Flex,
    NdArray,
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    Autodiff
)]
pub trait DenseOps: Backend {
    /// `act(x W + b)`: `x` `[n, d_in]`, `weight` `[d_in, d_out]`, `bias` `[d_out]` ->
    /// `[n, d_out]`.
    fn fused_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        dense_by_ops::<Self>(x, weight, bias, activation)
    }

    /// The gradient at the layer's pre-activation from its output `y` and the gradient `grad`
    /// at the output: `grad act'(z)`, elementwise, `[n, d_out]`.
    fn dense_slope(
        y: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        slope_by_ops::<Self>(y, grad, activation)
    }

    /// The gradient at the layer's input: `dz W^T`, `dz` `[n, d_out]`, `weight` `[d_in, d_out]`
    /// -> `[n, d_in]`.
    fn dense_input_grad(dz: FloatTensor<Self>, weight: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::float_matmul(dz, Self::float_transpose(weight))
    }

    /// The gradient at the layer's weight: `x^T dz`, `x` `[n, d_in]`, `dz` `[n, d_out]` ->
    /// `[d_in, d_out]`.
    fn dense_weight_grad(x: FloatTensor<Self>, dz: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::float_matmul(Self::float_transpose(x), dz)
    }

    /// [`DenseOps::fused_dense`] of M members at once: `x` `[n, d_in]` is M blocks of rows of
    /// `blocks[m]` rows each (in order, summing to n), `weight` `[M d_in, d_out]` member m's
    /// weight at rows `m d_in..`, `bias` `[M, d_out]`; block m of the output `[n, d_out]` is
    /// `act(x_m W_m + b_m)`.
    fn fused_dense_blocks(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        blocks: Vec<usize>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        blocks::dense_by_blocks::<Self>(x, weight, bias, &blocks, activation)
    }

    /// The gradient at the blocks' input: block m is `dz_m W_m^T`, `[n, d_in]`.
    fn dense_blocks_input_grad(
        dz: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        blocks: Vec<usize>,
    ) -> FloatTensor<Self> {
        blocks::input_grad_by_blocks::<Self>(dz, weight, &blocks)
    }

    /// The gradient at the stacked weight: rows `m d_in..` are `x_m^T dz_m`, `[M d_in, d_out]`.
    fn dense_blocks_weight_grad(
        x: FloatTensor<Self>,
        dz: FloatTensor<Self>,
        blocks: Vec<usize>,
    ) -> FloatTensor<Self> {
        blocks::weight_grad_by_blocks::<Self>(x, dz, &blocks)
    }
}

/// `act(x W + b)` from the backend's own ops, as burn's `Linear` and activations compute it.
fn dense_by_ops<B: Backend>(
    x: FloatTensor<B>,
    weight: FloatTensor<B>,
    bias: FloatTensor<B>,
    activation: LayerActivation,
) -> FloatTensor<B> {
    let d_out = weight.shape()[1];
    let z = B::float_add(
        B::float_matmul(x, weight),
        B::float_reshape(bias, Shape::new([1, d_out])),
    );
    match activation {
        LayerActivation::Identity => z,
        LayerActivation::Tanh => B::float_tanh(z),
        LayerActivation::Relu => B::relu(z),
    }
}

/// `grad act'(z)` from the output, by the backend's own ops (burn's tanh and relu backward).
fn slope_by_ops<B: Backend>(
    y: FloatTensor<B>,
    grad: FloatTensor<B>,
    activation: LayerActivation,
) -> FloatTensor<B> {
    match activation {
        LayerActivation::Identity => grad,
        LayerActivation::Tanh => crate::activation::tanh_backward_by_ops::<B>(y, grad),
        LayerActivation::Relu => B::relu_backward(y, grad),
    }
}

impl DenseOps for burn::backend::NdArray {}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
impl DenseOps for burn::backend::Cube {}

/// `act(x W + b)` on any device, differentiable where the tensors are: `x` `[n, d_in]`, `weight`
/// `[d_in, d_out]` (burn's `Linear` layout), `bias` `[d_out]` -> `[n, d_out]`.
pub fn dense(
    x: Tensor<2>,
    weight: Tensor<2>,
    bias: Tensor<1>,
    activation: LayerActivation,
) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as DenseOps>::fused_dense(
        x.into_dispatch(),
        weight.into_dispatch(),
        bias.into_dispatch(),
        activation,
    ))
}

/// [`dense`] of M members, each on its own block of rows (a member axis without padding: the
/// members' batches differ in size): `x` `[n, d_in]` is `blocks.len()` blocks of `blocks[m]`
/// rows, in order; `weight` `[M, d_in, d_out]`, `bias` `[M, d_out]` -> `[n, d_out]`, block m
/// being `act(x_m W_m + b_m)`.
///
/// One op and one autodiff node per layer for all members; on flex each block's products are
/// those of [`dense`] on that block alone (the same gemm calls on the same operands), so every
/// member's output and gradients are the bits it gets alone (tested).
pub fn dense_blocks(
    x: Tensor<2>,
    weight: Tensor<3>,
    bias: Tensor<2>,
    blocks: &[usize],
    activation: LayerActivation,
) -> Tensor<2> {
    let [members, d_in, d_out] = weight.dims();
    assert_eq!(members, blocks.len(), "dense_blocks: one block per member");
    assert_eq!(
        blocks.iter().sum::<usize>(),
        x.dims()[0],
        "dense_blocks: the blocks cover the rows"
    );
    Tensor::from_dispatch(<Dispatch as DenseOps>::fused_dense_blocks(
        x.into_dispatch(),
        weight.reshape([members * d_in, d_out]).into_dispatch(),
        bias.into_dispatch(),
        blocks.to_vec(),
        activation,
    ))
}

#[cfg(test)]
mod tests;
