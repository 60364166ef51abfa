//! The backward pass of [`TanhOps::fused_tanh`]: it keeps the output, so the gradient costs one
//! elementwise pass and no second tanh.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend};

use super::TanhOps;

#[derive(Debug)]
struct FusedTanh;

impl<B: Backend + TanhOps> Backward<B, 1> for FusedTanh {
    /// The forward output y.
    type State = FloatTensor<B>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let y = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| {
            B::fused_tanh_backward(y, grad)
        });
    }
}

impl<B: Backend + TanhOps, C: CheckpointStrategy> TanhOps for Autodiff<B, C> {
    fn fused_tanh(x: FloatTensor<Self>) -> FloatTensor<Self> {
        let node = x.node();
        let y = B::fused_tanh(x.into_primitive());
        // Compute-bound: a checkpointing strategy keeps y rather than recomputing it.
        match FusedTanh.prepare::<C>([node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => prep.finish(y.clone(), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}
