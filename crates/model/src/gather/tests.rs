use burn::tensor::{Device, Int, Tensor, TensorData};

use super::*;

/// Values with many distinct bits, and an index that repeats some of them and skips others.
fn inputs(device: &Device) -> (Tensor<1>, Tensor<1, Int>, Tensor<1>) {
    let values: Vec<f32> = (0..97)
        .map(|i| ((i * 53 % 41) as f32 - 20.0) / 7.0)
        .collect();
    let index: Vec<i32> = (0..1000).map(|i| i * 31 % 89).collect();
    let weights: Vec<f32> = (0..1000)
        .map(|i| ((i * 17 % 13) as f32 - 6.0) / 3.0)
        .collect();
    (
        Tensor::from_data(TensorData::new(values, [97]), device),
        Tensor::from_data(TensorData::new(index, [1000]), device),
        Tensor::from_data(TensorData::new(weights, [1000]), device),
    )
}

/// The gathered values and the gradient at `values` of `sum(weights * gathered)`.
fn run(pick: &dyn Fn(Tensor<1>, Tensor<1, Int>) -> Tensor<1>, device: &Device) -> [TensorData; 2] {
    let (values, index, weights) = inputs(device);
    let values = values.require_grad();
    let picked = pick(values.clone(), index);
    let grads = (picked.clone() * weights).sum().backward();
    [picked.into_data(), values.grad(&grads).unwrap().into_data()]
}

/// The same bits as burn's select and its backward, on flex and ndarray.
#[test]
fn gather_and_its_gradient_equal_select() {
    for device in [Device::flex().autodiff(), Device::ndarray().autodiff()] {
        let expected = run(&|v, i| v.select(0, i), &device);
        let got = run(&|v, i| gather(v, i), &device);
        for (got, expected) in got.iter().zip(&expected) {
            got.assert_eq(expected, true);
        }
    }
}

/// Indices stored as i64 give what i32 ones give.
#[test]
fn i64_indices_gather_the_same_values() {
    let device = Device::flex();
    let (values, index, _) = inputs(&device);
    let wide: Vec<i64> = index
        .clone()
        .into_data()
        .convert::<i64>()
        .to_vec::<i64>()
        .unwrap();
    let wide = Tensor::<1, Int>::from_data(TensorData::new(wide, [1000]), &device);
    gather(values.clone(), wide)
        .into_data()
        .assert_eq(&gather(values, index).into_data(), true);
}

/// Without gradients (an inference device), the op is the plain gather.
#[test]
fn gather_on_an_inference_device() {
    let device = Device::flex();
    let values = Tensor::<1>::from_floats([0.5, 1.5, 2.5], &device);
    let index = Tensor::<1, Int>::from_ints([2, 0, 2, 1], &device);
    let picked = gather(values, index).into_data().to_vec::<f32>().unwrap();
    assert_eq!(picked, vec![2.5, 0.5, 2.5, 1.5]);
}

#[test]
#[should_panic]
fn an_index_out_of_range_panics() {
    let device = Device::flex();
    let values = Tensor::<1>::from_floats([0.5, 1.5], &device);
    let index = Tensor::<1, Int>::from_ints([2], &device);
    let _ = gather(values, index).into_data();
}
