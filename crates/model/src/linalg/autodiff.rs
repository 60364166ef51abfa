//! The backward passes of [`CholeskyOps::cholesky_fused`] and
//! [`CholeskyOps::solve_lower_transposed_fused`]: one node each, keeping the input and the output.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend};

use super::CholeskyOps;

#[derive(Debug)]
struct Factor;

#[derive(Debug)]
struct SolveLowerTransposed;

impl<B: Backend + CholeskyOps> Backward<B, 1> for Factor {
    /// The input, the factor and the floor.
    type State = (FloatTensor<B>, FloatTensor<B>, f64);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (a, factor, floor) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| {
            B::cholesky_fused_backward(a, factor, grad, floor)
        });
    }
}

impl<B: Backend + CholeskyOps> Backward<B, 2> for SolveLowerTransposed {
    /// The factor L and the solution X.
    type State = (FloatTensor<B>, FloatTensor<B>);

    /// B's gradient is L^-1 Xbar; L's, -tril(X Bbar^T), needs B's.
    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_lower, node_rhs] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (lower, x) = ops.state;
        let grad_rhs = B::solve_lower_transposed_rhs_grad(lower, grad);
        if let Some(node) = node_lower {
            let grad_lower = B::solve_lower_transposed_lower_grad(x, grad_rhs.clone());
            grads.register::<B>(node.id, grad_lower);
        }
        if let Some(node) = node_rhs {
            grads.register::<B>(node.id, grad_rhs);
        }
    }
}

impl<B: Backend + CholeskyOps, C: CheckpointStrategy> CholeskyOps for Autodiff<B, C> {
    fn cholesky_fused(a: FloatTensor<Self>, floor: f64) -> FloatTensor<Self> {
        let node = a.node();
        let a = a.into_primitive();
        // Compute-bound: a checkpointing strategy keeps the output rather than recomputing it.
        match Factor.prepare::<C>([node]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let factor = B::cholesky_fused(a.clone(), floor);
                prep.finish((a, factor.clone(), floor), factor)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::cholesky_fused(a, floor)),
        }
    }

    fn solve_lower_transposed_fused(
        lower: FloatTensor<Self>,
        rhs: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let nodes = [lower.node(), rhs.node()];
        let (lower, rhs) = (lower.into_primitive(), rhs.into_primitive());
        match SolveLowerTransposed
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let x = B::solve_lower_transposed_fused(lower.clone(), rhs);
                prep.finish((lower, x.clone()), x)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::solve_lower_transposed_fused(lower, rhs)),
        }
    }
}
