//! The gather and its scatter-add on burn-flex: one loop each over f32 values and i32 or i64
//! indices (other dtypes fall back to flex's select).

use burn::backend::flex::FlexTensor;
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::Flex;
use burn::tensor::{DType, TensorData};

use super::GatherOps;

/// `out[i] = values[index[i]]`; an index out of range panics, as flex's select does.
fn gather_by<I: Copy>(values: &[f32], index: &[I], to_usize: impl Fn(I) -> usize) -> Vec<f32> {
    index.iter().map(|&i| values[to_usize(i)]).collect()
}

/// `out[index[i]] += grad[i]` in index order, from zeros.
fn scatter_add_by<I: Copy>(
    grad: &[f32],
    index: &[I],
    n: usize,
    to_usize: impl Fn(I) -> usize,
) -> Vec<f32> {
    assert_eq!(
        grad.len(),
        index.len(),
        "scatter-add: one gradient per index"
    );
    let mut out = vec![0.0f32; n];
    for (&g, &i) in grad.iter().zip(index) {
        out[to_usize(i)] += g;
    }
    out
}

/// A negative index is out of range: it becomes one that panics on use.
fn from_i32(i: i32) -> usize {
    usize::try_from(i).unwrap_or(usize::MAX)
}

fn from_i64(i: i64) -> usize {
    usize::try_from(i).unwrap_or(usize::MAX)
}

impl GatherOps for Flex {
    fn gather_values(values: FloatTensor<Self>, index: IntTensor<Self>) -> FloatTensor<Self> {
        let (values, index) = (values.to_contiguous(), index.to_contiguous());
        let out = match (values.as_slice::<f32>(), index.dtype()) {
            (Some(v), DType::I32) => index.as_slice::<i32>().map(|i| gather_by(v, i, from_i32)),
            (Some(v), DType::I64) => index.as_slice::<i64>().map(|i| gather_by(v, i, from_i64)),
            _ => None,
        };
        match out {
            Some(out) => {
                let m = out.len();
                FlexTensor::from_data(TensorData::new(out, [m]))
            }
            None => Flex::float_select(values, 0, index),
        }
    }

    fn scatter_add_values(
        grad: FloatTensor<Self>,
        index: IntTensor<Self>,
        n: usize,
    ) -> FloatTensor<Self> {
        let (grad, index) = (grad.to_contiguous(), index.to_contiguous());
        let out = match (grad.as_slice::<f32>(), index.dtype()) {
            (Some(g), DType::I32) => index
                .as_slice::<i32>()
                .map(|i| scatter_add_by(g, i, n, from_i32)),
            (Some(g), DType::I64) => index
                .as_slice::<i64>()
                .map(|i| scatter_add_by(g, i, n, from_i64)),
            _ => None,
        };
        match out {
            Some(out) => FlexTensor::from_data(TensorData::new(out, [n])),
            None => super::scatter_add_by_ops::<Flex>(grad, index, n),
        }
    }
}
