//! tanh on burn-flex: a rational approximation in one pass the compiler vectorises.
//!
//! tanh(x) = x p(x^2) / q(x^2) with the degree 13/6 minimax coefficients of Eigen's
//! `ptanh_float` (also XLA's and onnxruntime's), on x clamped to +-7.9053, beyond which tanh
//! rounds to +-1 in f32. The error is under 4e-7 absolute (3.5e-7 at worst, near x = 6; tests
//! in `super`), and the odd form keeps the relative precision near 0. Branch-free, so on x86-64
//! with AVX2 the loop runs eight lanes at a time (the CPU is checked at run time; the portable
//! build is SSE2).

use burn::backend::flex::FlexTensor;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::Flex;
use burn::tensor::{DType, TensorData};

use super::TanhOps;

impl TanhOps for Flex {
    fn fused_tanh(mut x: FloatTensor<Self>) -> FloatTensor<Self> {
        if x.dtype() != DType::F32 {
            return Flex::float_tanh(x);
        }
        if x.is_unique() {
            if let Some((start, end)) = x.layout().contiguous_offsets() {
                tanh_in_place(&mut x.storage_mut::<f32>()[start..end]);
                return x;
            }
        }
        let x = x.to_contiguous();
        let src = x.as_slice::<f32>().expect("a contiguous f32 tensor");
        let mut out = src.to_vec();
        tanh_in_place(&mut out);
        FlexTensor::from_data(TensorData::new(out, x.layout().shape().clone()))
    }

    fn fused_tanh_backward(y: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        if y.dtype() != DType::F32 || grad.dtype() != DType::F32 {
            return super::tanh_backward_by_ops::<Flex>(y, grad);
        }
        with_output_slope(y, grad, slope_in_place)
    }
}

/// Elementwise passes over at least this many elements are split over the threads of the pool
/// (each part a multiple of 64 elements, so every part but the last runs whole vectors).
const SPLIT_ELEMENTS: usize = 1 << 15;

/// Applies `slope(grads, y)` to the f32 gradient `grad` from the f32 output `y` of an
/// elementwise op, in place when the gradient is not shared (copy-on-write, the usual case).
/// Large gradients are split into one part per thread; the slope is elementwise, so the parts
/// give the same bits as one pass.
pub(crate) fn with_output_slope(
    y: FlexTensor,
    grad: FlexTensor,
    slope: impl Fn(&mut [f32], &[f32]) + Sync,
) -> FlexTensor {
    let y = y.to_contiguous();
    let y = y.as_slice::<f32>().expect("a contiguous f32 tensor");
    let mut grad = if grad.is_contiguous() {
        grad
    } else {
        grad.to_contiguous()
    };
    let (start, end) = grad.layout().contiguous_offsets().expect("contiguous");
    let grads = &mut grad.storage_mut::<f32>()[start..end];
    assert_eq!(
        grads.len(),
        y.len(),
        "slope: gradient and output differ in size"
    );
    match part_len(grads.len()) {
        None => slope(grads, y),
        Some(len) => {
            use rayon::prelude::*;
            grads
                .par_chunks_mut(len)
                .zip(y.par_chunks(len))
                .for_each(|(g, y)| slope(g, y));
        }
    }
    grad
}

/// The length of each part of a split elementwise pass over `len` elements, `None` to run it in
/// one piece (small, or a pool of one thread).
fn part_len(len: usize) -> Option<usize> {
    let threads = rayon::current_num_threads();
    if len < SPLIT_ELEMENTS || threads <= 1 {
        return None;
    }
    Some(len.div_ceil(threads).next_multiple_of(64))
}

/// `tanh(x)` within 4e-7, branch-free.
#[inline(always)]
// The coefficients as published (Eigen's `ptanh_float`); f32 rounds them.
#[allow(clippy::excessive_precision)]
fn tanh(x: f32) -> f32 {
    const A: [f32; 7] = [
        -2.76076847742355e-16,
        2.00018790482477e-13,
        -8.60467152213735e-11,
        5.12229709037114e-08,
        1.48572235717979e-05,
        6.37261928875436e-04,
        4.89352455891786e-03,
    ];
    const B: [f32; 4] = [
        1.19825839466702e-06,
        1.18534705686654e-04,
        2.26843463243900e-03,
        4.89352518554385e-03,
    ];
    const LIMIT: f32 = 7.90531110763549805;
    let x = x.clamp(-LIMIT, LIMIT);
    let x2 = x * x;
    let p = A[1..].iter().fold(A[0], |p, a| p * x2 + a);
    let q = B[1..].iter().fold(B[0], |q, b| q * x2 + b);
    x * p / q
}

/// `grads[i] *= 1 - y[i]^2`.
pub(crate) fn slope_in_place(grads: &mut [f32], y: &[f32]) {
    assert_eq!(
        grads.len(),
        y.len(),
        "tanh backward: gradient and output differ in size"
    );
    dispatch(grads, |grads| {
        for (g, y) in grads.iter_mut().zip(y) {
            *g *= 1.0 - y * y;
        }
    });
}

/// `xs[i] = tanh(xs[i])`.
pub(crate) fn tanh_in_place(xs: &mut [f32]) {
    dispatch(xs, |xs| xs.iter_mut().for_each(|x| *x = tanh(*x)));
}

/// Runs `body` compiled for AVX-512 when the CPU has it (16 lanes), else for AVX2 + FMA when the
/// CPU has them, and for the baseline otherwise.
#[inline(always)]
fn dispatch(xs: &mut [f32], body: impl Fn(&mut [f32])) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
        unsafe fn avx512(xs: &mut [f32], body: &impl Fn(&mut [f32])) {
            body(xs)
        }
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU supports the features `avx512` was compiled for.
            return unsafe { avx512(xs, &body) };
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2(xs: &mut [f32], body: &impl Fn(&mut [f32])) {
            body(xs)
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features `avx2` was compiled for.
            return unsafe { avx2(xs, &body) };
        }
    }
    body(xs)
}
