//! The backward pass of [`GatherOps::gather_values`]: it keeps the index and the length of the
//! gathered tensor, and scatters the gradient back.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Autodiff, Backend, TensorMetadata};

use super::GatherOps;

#[derive(Debug)]
struct Gather;

impl<B: Backend + GatherOps> Backward<B, 1> for Gather {
    /// The index and the number of values gathered from.
    type State = (IntTensor<B>, usize);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (index, n) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| {
            B::scatter_add_values(grad, index, n)
        });
    }
}

impl<B: Backend + GatherOps, C: CheckpointStrategy> GatherOps for Autodiff<B, C> {
    fn gather_values(values: FloatTensor<Self>, index: IntTensor<Self>) -> FloatTensor<Self> {
        let node = values.node();
        let values = values.into_primitive();
        let n = values.shape()[0];
        // Compute-bound, so that a checkpointing strategy keeps the output (this op has no
        // recomputation of its own).
        match Gather.prepare::<C>([node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let out = B::gather_values(values, index.clone());
                prep.finish((index, n), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::gather_values(values, index)),
        }
    }
}
