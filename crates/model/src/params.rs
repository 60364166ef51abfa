//! Flat views of a module's float parameters: for finite-difference checks, for methods that need
//! the gradient as one vector, and for comparing two models bit for bit.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Gradients, Tensor, TensorData};

/// All float parameters of `module`, concatenated in visiting order, as f64.
pub fn flatten<M: Module>(module: &M) -> Vec<f64> {
    struct Collect(Vec<f64>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let data = param
                .val()
                .into_data()
                .try_into_vec_as::<f64>()
                .expect("float tensor");
            self.0.extend(data);
        }
    }
    let mut c = Collect(Vec::new());
    module.visit(&mut c);
    c.0
}

/// The gradient of every float parameter of `module` in `grads`, in the order of [`flatten`]
/// (zeros for a parameter that received none).
pub fn gradient<M: Module>(module: &M, grads: &Gradients) -> Vec<f64> {
    struct Collect<'a>(Vec<f64>, &'a Gradients);
    impl ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let value = param.val();
            match value.grad(self.1) {
                Some(g) => self.0.extend(
                    g.into_data()
                        .try_into_vec_as::<f64>()
                        .expect("float tensor"),
                ),
                None => self
                    .0
                    .extend(std::iter::repeat_n(0.0, value.shape().num_elements())),
            }
        }
    }
    let mut c = Collect(Vec::new(), grads);
    module.visit(&mut c);
    c.0
}

/// `module` with its float parameters replaced by `values` (in the order of [`flatten`]); the
/// parameter ids are kept, so optimiser state still matches.
///
/// Panics when `values` is shorter than the number of parameters.
pub fn assign<M: Module>(module: M, values: &[f64]) -> M {
    struct Assign<'a>(&'a [f64]);
    impl ModuleMapper for Assign<'_> {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| {
                let shape = t.shape();
                let n = shape.num_elements();
                let (head, rest) = self.0.split_at(n);
                self.0 = rest;
                // f64 data: from_data converts to the device's float type, so f64 devices lose nothing.
                let data = TensorData::new(head.to_vec(), shape);
                let device = t.device();
                let fresh = Tensor::<D>::from_data(data, &device);
                if t.is_require_grad() {
                    fresh.require_grad()
                } else {
                    fresh
                }
            })
        }
    }
    module.map(&mut Assign(values))
}
