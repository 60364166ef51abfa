//! The member blocks of [`super::DenseOps::fused_dense_blocks`] by the backend's own ops: each
//! block through the two-dimensional op, the results joined. What flex replaces with one output
//! buffer (`super::flex`); any other backend computes each member as it would alone.

use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, TensorMetadata};
use burn::tensor::{Shape, Slice};

use super::{DenseOps, LayerActivation};

/// Rows `start..start + len` of a 2-D tensor (a view where the backend has them).
pub(super) fn rows<B: Backend>(t: FloatTensor<B>, start: usize, len: usize) -> FloatTensor<B> {
    let slices = [
        Slice::new(start as isize, Some((start + len) as isize), 1),
        Slice::full(),
    ];
    B::float_slice(t, &slices)
}

/// The start of every block and its length.
pub(super) fn offsets(blocks: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    blocks.iter().scan(0, |at, &len| {
        let start = *at;
        *at += len;
        Some((start, len))
    })
}

pub(super) fn dense_by_blocks<B: Backend + DenseOps>(
    x: FloatTensor<B>,
    weight: FloatTensor<B>,
    bias: FloatTensor<B>,
    blocks: &[usize],
    activation: LayerActivation,
) -> FloatTensor<B> {
    let d_in = weight.shape()[0] / blocks.len();
    let d_out = weight.shape()[1];
    let parts = offsets(blocks)
        .enumerate()
        .map(|(m, (start, len))| {
            let b = B::float_reshape(rows::<B>(bias.clone(), m, 1), Shape::new([d_out]));
            let w = rows::<B>(weight.clone(), m * d_in, d_in);
            B::fused_dense(rows::<B>(x.clone(), start, len), w, b, activation)
        })
        .collect();
    B::float_cat(parts, 0)
}

pub(super) fn input_grad_by_blocks<B: Backend + DenseOps>(
    dz: FloatTensor<B>,
    weight: FloatTensor<B>,
    blocks: &[usize],
) -> FloatTensor<B> {
    let d_in = weight.shape()[0] / blocks.len();
    let parts = offsets(blocks)
        .enumerate()
        .map(|(m, (start, len))| {
            let w = rows::<B>(weight.clone(), m * d_in, d_in);
            B::dense_input_grad(rows::<B>(dz.clone(), start, len), w)
        })
        .collect();
    B::float_cat(parts, 0)
}

pub(super) fn weight_grad_by_blocks<B: Backend + DenseOps>(
    x: FloatTensor<B>,
    dz: FloatTensor<B>,
    blocks: &[usize],
) -> FloatTensor<B> {
    let parts = offsets(blocks)
        .map(|(start, len)| {
            B::dense_weight_grad(
                rows::<B>(x.clone(), start, len),
                rows::<B>(dz.clone(), start, len),
            )
        })
        .collect();
    B::float_cat(parts, 0)
}

/// The gradient at the stacked bias: row m is the sum of block m of `dz` over its rows, as
/// [`super::DenseOps::fused_dense`]'s backward sums one member's `[M, d_out]`.
pub(super) fn bias_grad_by_blocks<B: Backend>(
    dz: FloatTensor<B>,
    blocks: &[usize],
) -> FloatTensor<B> {
    let parts = offsets(blocks)
        .map(|(start, len)| B::float_sum_dim(rows::<B>(dz.clone(), start, len), 0))
        .collect();
    B::float_cat(parts, 0)
}
