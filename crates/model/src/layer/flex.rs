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

use std::mem::MaybeUninit;

use burn::backend::flex::FlexTensor;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::Flex;
use burn::tensor::{DType, TensorData};
use rayon::prelude::*;

use super::{slope_by_ops, DenseOps, LayerActivation};
use crate::activation::{slope_in_place, tanh_in_place, with_output_slope};

/// Products of at least this many multiply-adds (m n k) are split by output rows over the
/// threads of the pool; below it a split costs more in waking a thread than it saves.
const SPLIT_WORK: usize = 1 << 18;

/// The fewest output rows a part of a split product gets: gemm's f32 microkernel is 16 rows
/// tall on AVX2 (two 8-lane registers), so thinner parts would run it half empty.
const MIN_PART_ROWS: usize = 16;

/// A 2-D f32 operand of a product: its data, offset and (row, column) strides.
#[derive(Clone, Copy)]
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

    /// Rows `start..start + rows` of the operand (a view).
    fn rows(&self, start: usize, rows: usize) -> Self {
        debug_assert!(start + rows <= self.rows, "dense layer: rows out of range");
        Self {
            offset: (self.offset as isize + start as isize * self.row_stride) as usize,
            rows,
            ..*self
        }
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

/// `act(bias + lhs rhs)` as a fresh row-major `[m, n]` tensor (`bias` `[n]` added to every row;
/// without one, the product alone), `act` applied in place to each part of the output.
///
/// A large product is split by output rows into one part per thread of the pool (rayon's
/// current one: the session's); each part writes its rows' start (the bias, or zeros), runs one
/// single-threaded gemm over them and `act` while they are in cache. Every output element is then
/// computed by the same sequence of multiply-adds as in one gemm over all rows (gemm's depth
/// blocking depends on `k` alone), so the result is the same to the bit whatever the number of
/// threads. gemm's own threading splits these thin products (64 columns) into many small jobs
/// and spent more in synchronisation than it saved: on the 80 x 80 tanh step (2 cores) it took
/// 5 % off the single-threaded products, this split about 20 %.
fn product(
    lhs: &Operand,
    rhs: &Operand,
    bias: Option<&[f32]>,
    act: impl Fn(&mut [f32]) + Sync,
) -> FlexTensor {
    let (m, n) = (lhs.rows, rhs.cols);
    let mut out: Vec<f32> = Vec::with_capacity(m * n);
    product_to(lhs, rhs, bias, &act, &mut out.spare_capacity_mut()[..m * n]);
    // SAFETY: `product_to` wrote all of the first m n elements.
    unsafe { out.set_len(m * n) };
    FlexTensor::from_data(TensorData::new(out, [m, n]))
}

/// [`product`] into `spare` (`[lhs.rows, rhs.cols]`, row-major), which it writes in full: the
/// body that one product and each member block of [`DenseOps::fused_dense_blocks`] share, so
/// that a block's bits are those of the product on that block alone.
fn product_to(
    lhs: &Operand,
    rhs: &Operand,
    bias: Option<&[f32]>,
    act: &(impl Fn(&mut [f32]) + Sync),
    spare: &mut [MaybeUninit<f32>],
) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert_eq!(k, rhs.rows, "dense layer: inner sizes differ");
    assert_eq!(spare.len(), m * n, "dense layer: output size");
    // The bias as a row of the uninitialised output, so that each row is one copy (a memcpy).
    let bias_row: Option<Vec<MaybeUninit<f32>>> = bias.map(|b| {
        assert_eq!(b.len(), n, "dense layer: one bias per output");
        b.iter().map(|&x| MaybeUninit::new(x)).collect()
    });
    let part = |first_row: usize, part: &mut [MaybeUninit<f32>]| {
        match &bias_row {
            None => part.fill(MaybeUninit::new(0.0)),
            Some(b) => part.chunks_mut(n).for_each(|row| row.copy_from_slice(b)),
        }
        // SAFETY: every element of `part` was written just above.
        let part = unsafe { &mut *(part as *mut [MaybeUninit<f32>] as *mut [f32]) };
        let rows = part.len() / n;
        product_into(&lhs.rows(first_row, rows), rhs, part, bias.is_some());
        act(part);
    };
    let parts = if m.saturating_mul(n).saturating_mul(k) >= SPLIT_WORK {
        rayon::current_num_threads().min(m / MIN_PART_ROWS).max(1)
    } else {
        1
    };
    if n > 0 && m > 0 {
        if parts <= 1 {
            part(0, spare);
        } else {
            let rows_per_part = m.div_ceil(parts);
            spare
                .par_chunks_mut(rows_per_part * n)
                .enumerate()
                .for_each(|(i, out)| part(i * rows_per_part, out));
        }
    }
}

/// Member `i`'s products of [`DenseOps::fused_dense_blocks`] and its gradients, each into its
/// part of one `[rows, cols]` output: `each(i, part)` writes part i (`sizes[i]` rows) in full.
fn blocks_to(
    rows: usize,
    cols: usize,
    sizes: impl Iterator<Item = usize>,
    mut each: impl FnMut(usize, &mut [MaybeUninit<f32>]),
) -> FlexTensor {
    let mut out: Vec<f32> = Vec::with_capacity(rows * cols);
    let mut spare = &mut out.spare_capacity_mut()[..rows * cols];
    for (i, size) in sizes.enumerate() {
        let (part, rest) = spare.split_at_mut(size * cols);
        each(i, part);
        spare = rest;
    }
    assert!(spare.is_empty(), "dense layer: the blocks cover the rows");
    // SAFETY: the parts cover the rows x cols elements and each was written in full.
    unsafe { out.set_len(rows * cols) };
    FlexTensor::from_data(TensorData::new(out, [rows, cols]))
}

/// `out := out + lhs rhs` (`read_init`) or `out := lhs rhs`, on this thread; `out` row-major
/// `[lhs.rows, rhs.cols]`.
fn product_into(lhs: &Operand, rhs: &Operand, out: &mut [f32], read_init: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert_eq!(out.len(), m * n, "dense layer: output part size");
    // SAFETY: the pointers address `m x k`, `k x n` and `m x n` elements within their slices at
    // the given strides (flex's layouts describe their storage; `out` is contiguous `m x n`).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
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
            gemm::Parallelism::None,
        );
    }
}

/// The activation applied in place over a product.
fn in_place(activation: LayerActivation) -> fn(&mut [f32]) {
    match activation {
        LayerActivation::Identity => |_| {},
        LayerActivation::Tanh => tanh_in_place,
        LayerActivation::Relu => relu_in_place,
    }
}

/// `xs[i] = relu(xs[i])` as flex's relu computes it: NaN propagates.
fn relu_in_place(xs: &mut [f32]) {
    xs.iter_mut()
        .for_each(|x| *x = if x.is_nan() || *x > 0.0 { *x } else { 0.0 });
}

/// `grads[i] = 0` where `y[i]` is neither NaN nor positive, as flex's relu backward computes it.
/// Written as a select, not a conditional store, so that it vectorises (a branch per element
/// mispredicted on half of them: 18 % of the 80 x 80 relu step).
fn relu_slope_in_place(grads: &mut [f32], y: &[f32]) {
    assert_eq!(grads.len(), y.len(), "relu backward: sizes differ");
    for (g, y) in grads.iter_mut().zip(y) {
        *g = if y.is_nan() || *y > 0.0 { *g } else { 0.0 };
    }
}

/// Whether a tensor's strides can be given to gemm as they are (no negative or broadcast ones).
fn plain(o: &Operand) -> bool {
    o.row_stride > 0 && o.col_stride > 0
}

/// A layer's input, weight and (contiguous) bias as gemm operands, `None` where one cannot be
/// given to gemm as it is (the caller then takes burn's ops).
fn layer_operands<'a>(
    x: &'a FlexTensor,
    weight: &'a FlexTensor,
    bias: &'a FlexTensor,
) -> Option<(Operand<'a>, Operand<'a>, &'a [f32])> {
    Some((
        Operand::of(x).filter(plain)?,
        Operand::of(weight).filter(plain)?,
        bias.as_slice::<f32>()?,
    ))
}

impl DenseOps for Flex {
    fn fused_dense(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let bias = bias.to_contiguous();
        let Some((lhs, rhs, b)) = layer_operands(&x, &weight, &bias) else {
            return super::dense_by_ops::<Flex>(x, weight, bias, activation);
        };
        product(&lhs, &rhs, Some(b), in_place(activation))
    }

    fn fused_dense_blocks(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        blocks: Vec<usize>,
        activation: LayerActivation,
    ) -> FloatTensor<Self> {
        let bias = bias.to_contiguous();
        let Some((lhs, rhs, b)) = layer_operands(&x, &weight, &bias) else {
            return super::blocks::dense_by_blocks::<Flex>(x, weight, bias, &blocks, activation);
        };
        let (d_in, d_out) = (rhs.rows / blocks.len(), rhs.cols);
        let act = in_place(activation);
        let starts: Vec<(usize, usize)> = super::blocks::offsets(&blocks).collect();
        blocks_to(lhs.rows, d_out, blocks.iter().copied(), |m, part| {
            let (start, len) = starts[m];
            let bias = &b[m * d_out..(m + 1) * d_out];
            let w = rhs.rows(m * d_in, d_in);
            product_to(&lhs.rows(start, len), &w, Some(bias), &act, part);
        })
    }

    fn dense_blocks_input_grad(
        dz: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        blocks: Vec<usize>,
    ) -> FloatTensor<Self> {
        let (Some(g), Some(w)) = (
            Operand::of(&dz).filter(plain),
            Operand::of(&weight).filter(plain),
        ) else {
            return super::blocks::input_grad_by_blocks::<Flex>(dz, weight, &blocks);
        };
        let d_in = w.rows / blocks.len();
        let starts: Vec<(usize, usize)> = super::blocks::offsets(&blocks).collect();
        blocks_to(g.rows, d_in, blocks.iter().copied(), |m, part| {
            let (start, len) = starts[m];
            let w = w.rows(m * d_in, d_in).t();
            product_to(&g.rows(start, len), &w, None, &|_: &mut [f32]| {}, part);
        })
    }

    fn dense_blocks_weight_grad(
        x: FloatTensor<Self>,
        dz: FloatTensor<Self>,
        blocks: Vec<usize>,
    ) -> FloatTensor<Self> {
        let (Some(x), Some(g)) = (
            Operand::of(&x).filter(plain),
            Operand::of(&dz).filter(plain),
        ) else {
            return super::blocks::weight_grad_by_blocks::<Flex>(x, dz, &blocks);
        };
        let (d_in, d_out) = (x.cols, g.cols);
        let starts: Vec<(usize, usize)> = super::blocks::offsets(&blocks).collect();
        let sizes = std::iter::repeat_n(d_in, blocks.len());
        blocks_to(blocks.len() * d_in, d_out, sizes, |m, part| {
            let (start, len) = starts[m];
            let (x, g) = (x.rows(start, len).t(), g.rows(start, len));
            product_to(&x, &g, None, &|_: &mut [f32]| {}, part);
        })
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
            (Some(dz), Some(w)) => product(&dz, &w.t(), None, |_| {}),
            _ => Flex::float_matmul(dz, Flex::float_transpose(weight)),
        }
    }

    fn dense_weight_grad(x: FloatTensor<Self>, dz: FloatTensor<Self>) -> FloatTensor<Self> {
        match (
            Operand::of(&x).filter(plain),
            Operand::of(&dz).filter(plain),
        ) {
            (Some(x), Some(dz)) => product(&x.t(), &dz, None, |_| {}),
            _ => Flex::float_matmul(Flex::float_transpose(x), dz),
        }
    }
}
