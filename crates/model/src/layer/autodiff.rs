//! The backward pass of [`DenseOps::fused_dense`]: one node keeps the layer's input, weight and
//! output, and gives the gradients of all three parents from them.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, TensorMetadata};
use burn::tensor::Shape;

use super::{DenseOps, LayerActivation};

#[derive(Debug)]
struct FusedDense;

#[derive(Debug)]
struct FusedDenseBlocks;

impl<B: Backend + DenseOps> Backward<B, 3> for FusedDenseBlocks {
    /// The input x, the stacked weight, the output y, the members' blocks of rows and the
    /// activation.
    type State = (
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        Vec<usize>,
        LayerActivation,
    );

    /// [`FusedDense`]'s backward on each member's block: the same slope over the whole output
    /// (elementwise), then per block the products and the bias sum of one member's layer.
    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x, weight, y, blocks, activation) = ops.state;
        let dz = B::dense_slope(y, grad, activation);
        if let Some(node) = node_bias {
            let db = super::blocks::bias_grad_by_blocks::<B>(dz.clone(), &blocks);
            grads.register::<B>(node.id, db);
        }
        if let Some(node) = node_weight {
            let dw = B::dense_blocks_weight_grad(x, dz.clone(), blocks.clone());
            grads.register::<B>(node.id, dw);
        }
        if let Some(node) = node_x {
            let dx = B::dense_blocks_input_grad(dz, weight, blocks);
            grads.register::<B>(node.id, dx);
        }
    }
}

impl<B: Backend + DenseOps> Backward<B, 3> for FusedDense {
    /// The input x, the weight W, the output y and the activation.
    type State = (
        FloatTensor<B>,
        FloatTensor<B>,
        FloatTensor<B>,
        LayerActivation,
    );

    /// With dz = grad act'(z): dx = dz W^T, dW = x^T dz, db = the sum of dz over rows, as burn's
    /// matmul and broadcast-add nodes compute them.
    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x, weight, y, activation) = ops.state;
        let dz = B::dense_slope(y, grad, activation);
        if let Some(node) = node_bias {
            let d_out = weight.shape()[1];
            let db = B::float_reshape(B::float_sum_dim(dz.clone(), 0), Shape::new([d_out]));
            grads.register::<B>(node.id, db);
        }
        if let Some(node) = node_weight {
            let dw = B::dense_weight_grad(x, dz.clone());
            grads.register::<B>(node.id, dw);
        }
        if let Some(node) = node_x {
            let dx = B::dense_input_grad(dz, weight);
            grads.register::<B>(node.id, dx);
        }
    }
}

impl<B: Backend + DenseOps, C: CheckpointStrategy> DenseOps for Autodiff<B, C> {
    fn fused_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let nodes = [x.node(), weight.node(), bias.node()];
        let (x, weight, bias) = (
            x.into_primitive(),
            weight.into_primitive(),
            bias.into_primitive(),
        );
        // Compute-bound: a checkpointing strategy keeps the output rather than recomputing it.
        match FusedDense.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let y = B::fused_dense(x.clone(), weight.clone(), bias, activation);
                prep.finish((x, weight, y.clone(), activation), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::fused_dense(x, weight, bias, activation)),
        }
    }

    fn fused_dense_blocks(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        blocks: Vec<usize>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let nodes = [x.node(), weight.node(), bias.node()];
        let (x, weight, bias) = (
            x.into_primitive(),
            weight.into_primitive(),
            bias.into_primitive(),
        );
        match FusedDenseBlocks
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let y = B::fused_dense_blocks(
                    x.clone(),
                    weight.clone(),
                    bias,
                    blocks.clone(),
                    activation,
                );
                prep.finish((x, weight, y.clone(), blocks, activation), y)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::fused_dense_blocks(x, weight, bias, blocks, activation))
            }
        }
    }
}
