//! The fused layer on burn-flex: the products by gemm (the crate flex's matmul calls, with the
//! same arguments), written into buffers this module allocates, the bias preloaded into the
//! forward product and the activation applied in place over it; the slope in place on the
//! gradient.
//!
//! Why not flex's matmul: flex 0.22.1 allocates every product as a zeroed `Vec<u8>` and then
//! copies it into a 16-byte aligned buffer (`FlexTensor::empty`), a memset, an allocation and a
//! copy per product; a `Vec<f32>` is taken as it is. The bias goes in as the product's initial
//! value (gemm's `dst := dst + lhs rhs`), which gives the sum flex's broadcast add gives (the
//! product is accumulated apart and added last) in one pass fewer.

use burn::backend::flex::FlexTensor;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::Flex;
use burn::tensor::{DType, TensorData};

use super::{slope_by_ops, DenseOps, LayerActivation};
use crate::activation::{slope_in_place, tanh_in_place, with_output_slope};

/// flex's threshold (m n k) above which a product runs on every thread of the pool.
const PARALLEL_THRESHOLD: usize = 192 * 192 * 192;

/// A 2-D f32 operand of a product: its data, offset and (row, column) strides.
struct Operand<'a> {
    data: &'a [f32],
    offset: usize,
    rows: usize,
    cols: usize,
    row_stride: isize,
    col_stride: isize,
}

impl<'a> Operand<'a> {
    /// `t` as a 2-D f32 operand, `None` for another rank or dtype.
    fn of(t: &'a FlexTensor) -> Option<Self> {
        let layout = t.layout();
        let (shape, strides) = (layout.shape(), layout.strides());
        if t.dtype() != DType::F32 || shape.num_dims() != 2 {
            return None;
        }
        Some(Self {
            data: t.storage::<f32>(),
            offset: layout.start_offset(),
            rows: shape[0],
            cols: shape[1],
            row_stride: strides[0],
            col_stride: strides[1],
        })
    }

    /// The operand transposed (a view: the strides swap).
    fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }
}

/// `init + lhs rhs` as a fresh row-major `[m, n]` tensor, `init` row-major `[m, n]` (zeros for a
/// plain product).
fn product(lhs: &Operand, rhs: &Operand, mut init: Vec<f32>, read_init: bool) -> FlexTensor {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert_eq!(k, rhs.rows, "dense layer: inner sizes differ");
    assert_eq!(init.len(), m * n, "dense layer: output buffer size");
    let parallelism = if m.saturating_mul(n).saturating_mul(k) >= PARALLEL_THRESHOLD {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the pointers address `m x k`, `k x n` and `m x n` elements within their slices at
    // the given strides (flex's layouts describe their storage; `init` is contiguous `m x n`).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            init.as_mut_ptr(),
            1,
            n as isize,
            read_init,
            lhs.data.as_ptr().add(lhs.offset),
            lhs.col_stride,
            lhs.row_stride,
            rhs.data.as_ptr().add(rhs.offset),
            rhs.col_stride,
            rhs.row_stride,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
    FlexTensor::from_data(TensorData::new(init, [m, n]))
}

/// `xs[i] = relu(xs[i])` as flex's relu computes it: NaN propagates.
fn relu_in_place(xs: &mut [f32]) {
    xs.iter_mut()
        .for_each(|x| *x = if x.is_nan() || *x > 0.0 { *x } else { 0.0 });
}

/// `grads[i] = 0` where `y[i]` is neither NaN nor positive, as flex's relu backward computes it.
fn relu_slope_in_place(grads: &mut [f32], y: &[f32]) {
    assert_eq!(grads.len(), y.len(), "relu backward: sizes differ");
    for (g, y) in grads.iter_mut().zip(y) {
        if !(y.is_nan() || *y > 0.0) {
            *g = 0.0;
        }
    }
}

/// Whether a tensor's strides can be given to gemm as they are (no negative or broadcast ones).
fn plain(o: &Operand) -> bool {
    o.row_stride > 0 && o.col_stride > 0
}

impl DenseOps for Flex {
    fn fused_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let bias = bias.to_contiguous();
        let (Some(lhs), Some(rhs), Some(b)) = (
            Operand::of(&x).filter(plain),
            Operand::of(&weight).filter(plain),
            bias.as_slice::<f32>(),
        ) else {
            return super::dense_by_ops::<Flex>(x, weight, bias, activation);
        };
        let (m, n) = (lhs.rows, rhs.cols);
        assert_eq!(b.len(), n, "dense layer: one bias per output");
        // Every row starts as the bias (`repeat` copies in doubling blocks).
        let init = b.repeat(m);
        let mut z = product(&lhs, &rhs, init, true);
        let out = z.storage_mut::<f32>();
        match activation {
            LayerActivation::Identity => {}
            LayerActivation::Tanh => tanh_in_place(out),
            LayerActivation::Relu => relu_in_place(out),
        }
        z
    }

    fn dense_slope(
        y: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let slope = match activation {
            LayerActivation::Identity => return grad,
            LayerActivation::Tanh => slope_in_place,
            LayerActivation::Relu => relu_slope_in_place,
        };
        if y.dtype() != DType::F32 || grad.dtype() != DType::F32 {
            return slope_by_ops::<Flex>(y, grad, activation);
        }
        with_output_slope(y, grad, slope)
    }

    fn dense_input_grad(dz: FloatTensor<Self>, weight: FloatTensor<Self>) -> FloatTensor<Self> {
        match (
            Operand::of(&dz).filter(plain),
            Operand::of(&weight).filter(plain),
        ) {
            (Some(dz), Some(w)) => {
                let len = dz.rows * w.rows;
                product(&dz, &w.t(), vec![0.0; len], false)
            }
            _ => Flex::float_matmul(dz, Flex::float_transpose(weight)),
        }
    }

    fn dense_weight_grad(x: FloatTensor<Self>, dz: FloatTensor<Self>) -> FloatTensor<Self> {
        match (
            Operand::of(&x).filter(plain),
            Operand::of(&dz).filter(plain),
        ) {
            (Some(x), Some(dz)) => {
                let len = x.cols * dz.cols;
                product(&x.t(), &dz, vec![0.0; len], false)
            }
            _ => Flex::float_matmul(Flex::float_transpose(x), dz),
        }
    }
}
