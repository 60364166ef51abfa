//! `values[index]` of a 1-D tensor, and its gradient (a scatter-add), as one backend extension
//! op.
//!
//! ```
//! use burn::tensor::{Device, Int, Tensor};
//! let device = Device::flex();
//! let values = Tensor::<1>::from_floats([0.5, 1.5, 2.5], &device);
//! let index = Tensor::<1, Int>::from_ints([2, 0, 2], &device);
//! let picked = fairl_model::gather::gather(values, index); // [2.5, 0.5, 2.5]
//! ```
//!
//! Why: Q gathers f of every (state, action, successor) slot of a batch from f of its distinct
//! successors (about 10,000 slots from 2,000 values on the 80 x 80 step), and the full-state
//! pass does the same for every state. burn-flex 0.22.1 selects from a 1-D tensor element by
//! element through a division and a remainder per axis, and from a 2-D one by a bounds-checked
//! row copy per index; its gradient scatters back the same way. Here both directions are one
//! plain loop. The values, and the order in which the gradient adds them (index order, from
//! zeros), are those of burn's select and its backward, so the bits are the same (tested on flex
//! and ndarray).

// NdArray is deprecated in burn but still selectable with `[backend] device = "ndarray"`.
#![allow(deprecated)]

mod autodiff;
mod flex;

use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{backend_extension, Backend, Dispatch, TensorMetadata};
use burn::tensor::IndexingUpdateOp;
use burn::tensor::{Int, Shape, Tensor};

/// The gather of a 1-D tensor and its gradient, implemented per backend.
#[backend_extension(
    Flex,
    NdArray,
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    Autodiff
)]
pub trait GatherOps: Backend {
    /// `values[index[i]]` for every i: `values` `[n]`, `index` `[m]` -> `[m]`.
    fn gather_values(values: FloatTensor<Self>, index: IntTensor<Self>) -> FloatTensor<Self> {
        Self::float_select(values, 0, index)
    }

    /// The gradient at `values` (`n` of them) from the gradient `grad` `[m]` at the gathered
    /// ones: `out[index[i]] += grad[i]` in index order, from zeros -> `[n]`.
    fn scatter_add_values(
        grad: FloatTensor<Self>,
        index: IntTensor<Self>,
        n: usize,
    ) -> FloatTensor<Self> {
        scatter_add_by_ops::<Self>(grad, index, n)
    }
}

/// `out[index[i]] += grad[i]` from zeros `[n]` by the backend's own ops, as burn's select
/// backward computes it.
fn scatter_add_by_ops<B: Backend>(
    grad: FloatTensor<B>,
    index: IntTensor<B>,
    n: usize,
) -> FloatTensor<B> {
    let zeros = B::float_zeros(Shape::new([n]), &grad.device(), grad.dtype().into());
    B::float_select_assign(zeros, 0, index, grad, IndexingUpdateOp::Add)
}

impl GatherOps for burn::backend::NdArray {}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
impl GatherOps for burn::backend::Cube {}

/// `values[index[i]]` for every i on any device, differentiable where `values` is: `values`
/// `[n]`, `index` `[m]` -> `[m]`.
pub fn gather(values: Tensor<1>, index: Tensor<1, Int>) -> Tensor<1> {
    Tensor::from_dispatch(<Dispatch as GatherOps>::gather_values(
        values.into_dispatch(),
        index.into_dispatch(),
    ))
}

#[cfg(test)]
mod tests;
