//! A sparse Gaussian-process VR function (Li & Burdick, section III-D).
//!
//! f is the posterior mean of a GP conditioned on learned values `f_u` at m supporting inputs
//! S_u, under the ARD kernel k(x, x') = beta exp(-sum_i lambda_i (x_i - x'_i)^2):
//!
//! ```text
//! f(s) = K(s, S_u) K_uu^-1 f_u          K_uu = beta (exp(-D_uu) + jitter I)
//! log prior = -f_u' K_uu^-1 f_u / 2 - log|K_uu| / 2 - m log(2 pi) / 2 + log p(beta) + sum_i log p(lambda_i)
//! ```
//!
//! (The author's public code multiplies by K_uu instead of solving with it and adds the prior term
//! with the wrong sign; this is the formula of the paper.) beta and lambda are learned in log space.
//!
//! Everything goes through one Cholesky factor L of `exp(-D_uu) + jitter I` (see
//! [`super::cholesky`]; [`GpVrConfig::factorisation`] picks the op recurrence or the fused op of
//! [`crate::linalg`]), never an inverse: W = K~(s, S_u) L^-T (K~ = K / beta) comes out of the
//! same recurrence as L, and log|K_uu| = m log beta + 2 sum log diag L. The jitter is relative to
//! beta.
//!
//! **Whitened coordinates** (`whiten = true`, the default). The learned vector is v with
//! f_u = sqrt(beta) L v, so f(s) = sqrt(beta) W v and f_u' K_uu^-1 f_u = |v|^2. For a fixed kernel
//! this is a linear change of coordinates, and jointly with beta and lambda a diffeomorphism, so
//! the objective (the paper's L_gp as a function of f_u and theta, log|K_uu| term included) and its
//! maxima are unchanged; only the optimiser's path differs. It matters in practice: in raw
//! coordinates f = W L^-1 f_u passes through K_uu^-1, whose condition number (up to 1 + m / jitter)
//! makes a plain Adam step on f_u swing f wildly: on 10 x 10 objectworlds (60 trajectories of 20
//! steps, 48 random supporting states, 40 epochs, seeds 1..7) raw coordinates reached a mean
//! pearson of -0.05, whitened ones 0.54 (the MLP: 0.54). `whiten = false` learns f_u itself (the
//! paper's algorithm as written): f = W z with z = L^-1 f_u and quadratic form
//! |z|^2 / beta; there f does not depend on beta at all (beta cancels in K(s, S_u) K_uu^-1).
//!
//! **The objective is unbounded above with flat kernel priors**: at f_u -> 0 the term
//! -m log(beta) / 2 grows without limit as beta -> 0, and lambda -> 0 makes K_uu nearly rank one,
//! which gains up to (m - 1) log(1 / jitter) / 2 (about 435 nats at m = 64). With many
//! demonstrations the likelihood reaches a good local optimum first; with few (128 pairs on a
//! 10 x 10 objectworld) the prior wins and f drifts to a constant. The training loss, which
//! includes `-w log_prior / N` (w the trainer's `model.prior_weight`, 1 the paper's), then keeps
//! falling below zero while the validation NLL rises to log |A|: early stopping on the validation
//! NLL picks the epoch before. Proper priors on beta and
//! lambda bound the objective.
//!
//! **A linear mean** (`linear_mean = true`, a departure from the paper, whose GP has the zero
//! mean): f(s) = x_s w + b + K(s, S_u) K_uu^-1 f_u, the kernel expansion on top of a learned linear
//! function of the features (Rasmussen & Williams 2006, section 2.7, with w and b outside the log
//! prior: no prior of their own, only the optimiser's weight decay). Away from the supporting
//! inputs the zero-mean GP reverts to 0; with the mean it reverts to the linear trend, which is
//! what objectworld's rewards follow between the objects.
//!
//! The supporting inputs are stored as frozen parameters (saved in the checkpoint, never
//! trained), together with a 0/1 `active` mask: a model always has `inducing` rows, whatever the
//! data offered, and inactive rows drop out exactly (identity row in K_uu, zero column in
//! K(s, S_u), zero f_u), so a checkpoint loads into a model built for any other MDP.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::{DType, Device, Tensor, TensorData};
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;
use serde::{Deserialize, Serialize};

use super::cholesky::{
    cholesky_augmented_by, log_det, solve_lower_transposed_by, AugmentedFactor, Factorisation,
};

/// Prior on a kernel parameter theta (beta, or each lambda_i), added to the log prior.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum KernelPrior {
    /// Flat in log theta: scale-free and uninformative (the paper's choice); adds nothing.
    None,
    /// log theta ~ Normal(mean, std^2): the density of the learned log-parameter.
    LogNormal {
        /// Mean of log theta; finite.
        mean: f64,
        /// Standard deviation of log theta; positive.
        std: f64,
    },
    /// theta ~ Gamma(shape, rate): (shape - 1) log theta - rate theta, up to a constant (the
    /// density of theta itself, as in GPIRL; no Jacobian of the log transform).
    Gamma {
        /// Shape of the Gamma distribution; positive.
        shape: f64,
        /// Rate (inverse scale) of the Gamma distribution; positive.
        rate: f64,
    },
}

impl KernelPrior {
    /// Checks the hyperparameters: std, shape and rate positive and finite, mean finite.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let positive = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(invalid!("{name} = {v} must be a positive number"))
            }
        };
        match *self {
            KernelPrior::None => Ok(()),
            KernelPrior::LogNormal { mean, std } => {
                if !mean.is_finite() {
                    return Err(invalid!("mean = {mean} must be finite"));
                }
                positive("std", std)
            }
            KernelPrior::Gamma { shape, rate } => {
                positive("shape", shape)?;
                positive("rate", rate)
            }
        }
    }

    /// The log density summed over the entries of `log_theta` `[k]`: `[1]`, or `None` for the
    /// flat prior.
    pub fn log_density(&self, log_theta: Tensor<1>) -> Option<Tensor<1>> {
        match *self {
            KernelPrior::None => None,
            KernelPrior::LogNormal { mean, std } => {
                let k = log_theta.dims()[0] as f64;
                let norm = k * (std * (2.0 * std::f64::consts::PI).sqrt()).ln();
                Some(
                    log_theta
                        .sub_scalar(mean)
                        .square()
                        .sum()
                        .mul_scalar(-0.5 / (std * std))
                        .sub_scalar(norm),
                )
            }
            KernelPrior::Gamma { shape, rate } => Some(
                (log_theta.clone().mul_scalar(shape - 1.0) - log_theta.exp().mul_scalar(rate))
                    .sum(),
            ),
        }
    }
}

/// Configuration of [`GpVr`]. `inducing_features` holds the supporting inputs row-major,
/// `[k, d_input]` with k <= `inducing`; the remaining rows are inactive. Left empty, the model has
/// the right shapes for loading a checkpoint (which restores the inputs) but computes f = 0 (with
/// `linear_mean`, f = x w + b).
#[derive(Config, Debug)]
pub struct GpVrConfig {
    /// Number d of input features.
    pub d_input: usize,
    /// Number m of supporting rows in the module (its parameter shapes).
    #[config(default = 64)]
    pub inducing: usize,
    /// Supporting inputs (features of S_u, in the model's feature scaling): `[k * d_input]`.
    #[config(default = "Vec::new()")]
    pub inducing_features: Vec<f32>,
    /// Added to the diagonal of exp(-D_uu), i.e. relative to beta; also the smallest squared
    /// pivot the factorisation lets through. Must be positive.
    #[config(default = 1e-6)]
    pub jitter: f64,
    /// Initial signal variance beta.
    #[config(default = 1.0)]
    pub beta_init: f64,
    /// Initial inverse squared length scale of every feature; 1 / d_input when absent, so the
    /// exponent is of order one for standardised features.
    #[config(default = "None")]
    pub lambda_init: Option<f64>,
    /// Prior on the signal variance beta.
    #[config(default = "KernelPrior::None")]
    pub beta_prior: KernelPrior,
    /// Prior on each inverse squared length scale lambda_i (summed over the features).
    #[config(default = "KernelPrior::None")]
    pub lambda_prior: KernelPrior,
    /// Compute the kernel matrices and the factorisation in f64 on devices that support it
    /// (every CPU backend, CUDA), whatever the model's float type. The posterior mean is as
    /// ill-conditioned as K_uu (condition number up to 1 + m / jitter): in f32, near-duplicate
    /// supporting inputs can move f by several percent, in f64 not measurably. The parameters stay
    /// in the model's type; only the intermediate algebra is promoted.
    #[config(default = true)]
    pub f64_algebra: bool,
    /// Learn f_u in whitened coordinates (see the module documentation).
    #[config(default = true)]
    pub whiten: bool,
    /// How the kernel matrix is factorised and back-substituted: the op-by-op recurrences
    /// (`Ops`, the default) or one fused op each with an analytic backward (`Fused`; see
    /// [`Factorisation`]).
    #[config(default = "Factorisation::Ops")]
    pub factorisation: Factorisation,
    /// A learned linear mean m(x) = w . x + b under the kernel expansion (see the module
    /// documentation); false, the paper's GP, has the zero mean.
    #[config(default = false)]
    pub linear_mean: bool,
}

/// The linear mean of [`GpVrConfig::linear_mean`]: m(x) = x w + b, learned from zero, outside the
/// GP's log prior (only the optimiser's weight decay acts on w and b).
#[derive(Module, Debug)]
pub struct LinearMean {
    /// `[d, 1]`.
    weight: Param<Tensor<2>>,
    /// `[1]`.
    bias: Param<Tensor<1>>,
}

impl LinearMean {
    /// `features` `[n, d]` -> m(x) `[n]`.
    fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let n = features.dims()[0];
        features.matmul(self.weight.val()).reshape([n]) + self.bias.val()
    }
}

/// The sparse GP VR function; see the module documentation.
#[derive(Module, Debug)]
pub struct GpVr {
    /// The learned values: v with f_u = sqrt(beta) L v when whitened, else f_u itself: `[m]`
    /// (inactive entries get no gradient).
    values: Param<Tensor<1>>,
    /// log beta: `[1]`.
    log_beta: Param<Tensor<1>>,
    /// log lambda: `[d]`.
    log_lambda: Param<Tensor<1>>,
    /// Supporting inputs, frozen: `[m, d]`.
    inducing: Param<Tensor<2>>,
    /// 1 for a supporting row in use, 0 for padding, frozen: `[m]`.
    active: Param<Tensor<1>>,
    /// The linear mean's weights `[d, 1]` and bias `[1]`, with `linear_mean`.
    mean: Option<LinearMean>,
    #[module(skip)]
    jitter: f64,
    #[module(skip)]
    beta_prior: KernelPrior,
    #[module(skip)]
    lambda_prior: KernelPrior,
    #[module(skip)]
    f64_algebra: bool,
    #[module(skip)]
    whiten: bool,
    #[module(skip)]
    factorisation: Factorisation,
}

impl GpVrConfig {
    /// Builds the module on `device`: f_u = 0, beta = `beta_init`, lambda = `lambda_init`.
    ///
    /// Panics when `inducing_features` is not a whole number of rows of `d_input` values, has
    /// more than `inducing` rows, or when `inducing`, `d_input`, `jitter` or `beta_init` is not
    /// positive.
    pub fn init(&self, device: &Device) -> GpVr {
        let (m, d) = (self.inducing, self.d_input);
        assert!(m > 0 && d > 0, "GpVrConfig: inducing = {m}, d_input = {d}");
        assert!(self.jitter > 0.0, "GpVrConfig: jitter must be positive");
        assert!(
            self.beta_init > 0.0,
            "GpVrConfig: beta_init must be positive"
        );
        let values = self.inducing_features.len();
        assert!(
            values.is_multiple_of(d) && values / d <= m,
            "GpVrConfig: {values} inducing values are not at most {m} rows of {d}"
        );
        let k = values / d;
        let mut inputs = self.inducing_features.clone();
        inputs.resize(m * d, 0.0);
        let active: Vec<f32> = (0..m).map(|i| if i < k { 1.0 } else { 0.0 }).collect();
        let lambda = self.lambda_init.unwrap_or(1.0 / d as f64);
        assert!(lambda > 0.0, "GpVrConfig: lambda_init must be positive");
        let vector = |v: Vec<f32>| {
            let n = v.len();
            Tensor::<1>::from_data(TensorData::new(v, [n]), device)
        };
        GpVr {
            values: Param::from_tensor(Tensor::zeros([m], device)),
            log_beta: Param::from_tensor(vector(vec![self.beta_init.ln() as f32])),
            log_lambda: Param::from_tensor(vector(vec![lambda.ln() as f32; d])),
            inducing: Param::from_tensor(Tensor::from_data(
                TensorData::new(inputs, [m, d]),
                device,
            ))
            .set_require_grad(false),
            active: Param::from_tensor(vector(active)).set_require_grad(false),
            mean: self.linear_mean.then(|| LinearMean {
                weight: Param::from_tensor(Tensor::zeros([d, 1], device)),
                bias: Param::from_tensor(Tensor::zeros([1], device)),
            }),
            jitter: self.jitter,
            beta_prior: self.beta_prior,
            lambda_prior: self.lambda_prior,
            f64_algebra: self.f64_algebra,
            whiten: self.whiten,
            factorisation: self.factorisation,
        }
    }
}

impl GpVr {
    /// `features`: `[n, d]` -> the posterior mean f `[n]`.
    ///
    /// f = K~(s, S_u) alpha with alpha = sqrt(beta) L^-T v (whitened) or L^-T L^-1 f_u (raw): the
    /// sequential solves only touch m-vectors, and the n rows cost one kernel and one matmul.
    pub fn forward(&self, features: Tensor<2>) -> Tensor<1> {
        let n = features.dims()[0];
        let m = self.size();
        let out = features.dtype();
        let p = self.params();
        let cross = p.unit_cross_kernel(features.clone().cast(p.dtype));
        let alpha = if self.whiten {
            let lower = p.factor(self.jitter, Vec::new()).lower;
            let v = p.values().reshape([m, 1]);
            solve_lower_transposed_by(&lower, v, self.factorisation)
                * p.log_beta.clone().mul_scalar(0.5).exp().reshape([1, 1])
        } else {
            let factor = p.factor(self.jitter, vec![p.values().reshape([1, m])]);
            let z = factor.extra.expect("the f_u row").transpose();
            solve_lower_transposed_by(&factor.lower, z, self.factorisation)
        };
        let f = cross.matmul(alpha).reshape([n]).cast(out);
        match &self.mean {
            Some(mean) => f + mean.forward(features),
            None => f,
        }
    }

    /// The GP prior term plus the kernel-parameter priors (see the module documentation): `[1]`.
    pub fn log_prior(&self) -> Tensor<1> {
        let m = self.size();
        let out = self.log_beta.val().dtype();
        let p = self.params();
        let log_beta = p.log_beta.clone();
        let (quad, diag) = if self.whiten {
            let factor = p.factor(self.jitter, Vec::new());
            (p.values().square().sum(), factor.diag)
        } else {
            let factor = p.factor(self.jitter, vec![p.values().reshape([1, m])]);
            let z = factor.extra.expect("the f_u row");
            (z.square().sum() * log_beta.clone().neg().exp(), factor.diag)
        };
        let active = p.active.clone().sum();
        let logdet = log_det(diag) + active.clone() * log_beta.clone();
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let mut prior = (quad + logdet).mul_scalar(-0.5) - active.mul_scalar(half_log_2pi);
        if let Some(b) = self.beta_prior.log_density(log_beta) {
            prior = prior + b;
        }
        if let Some(l) = self.lambda_prior.log_density(p.log_lambda) {
            prior = prior + l;
        }
        prior.cast(out)
    }

    /// The linear mean's weights and bias, with `linear_mean`.
    pub fn linear_mean(&self) -> Option<(Vec<f64>, f64)> {
        self.mean
            .as_ref()
            .map(|m| (read(m.weight.val()), read(m.bias.val())[0]))
    }

    /// Number m of supporting rows (active or not).
    pub fn size(&self) -> usize {
        self.values.val().dims()[0]
    }

    /// Number of active supporting rows.
    pub fn active_count(&self) -> usize {
        self.active
            .val()
            .into_data()
            .iter::<f64>()
            .filter(|&a| a > 0.5)
            .count()
    }

    /// How the kernel matrix is factorised (see [`Factorisation`]).
    pub fn factorisation(&self) -> Factorisation {
        self.factorisation
    }

    /// Whether the learned vector is whitened (see the module documentation).
    pub fn is_whitened(&self) -> bool {
        self.whiten
    }

    /// The signal variance beta.
    pub fn beta(&self) -> f64 {
        self.log_beta.val().exp().into_scalar::<f64>()
    }

    /// The inverse squared length scales lambda: `[d]`.
    pub fn lambda(&self) -> Vec<f64> {
        read(self.log_lambda.val().exp())
    }

    /// The kernel expansion's values f_u at the active supporting inputs: `[active]` (sqrt(beta) L
    /// v when whitened). With `linear_mean`, f there is f_u plus the mean x_u w + b.
    pub fn f_u(&self) -> Vec<f64> {
        let (m, k) = (self.size(), self.active_count());
        let p = self.params();
        let f_u = if self.whiten {
            let lower = p.factor(self.jitter, Vec::new()).lower;
            lower.matmul(p.values().reshape([m, 1])).reshape([m])
                * p.log_beta.clone().mul_scalar(0.5).exp()
        } else {
            p.values()
        };
        read(f_u)[..k].to_vec()
    }

    /// The active supporting inputs, row-major: `[active * d]`.
    pub fn inducing_features(&self) -> Vec<f64> {
        let k = self.active_count();
        let d = self.inducing.val().dims()[1];
        read(self.inducing.val().reshape([self.size() * d]))[..k * d].to_vec()
    }

    /// The parameters in the float type of the algebra (f64 when enabled and supported).
    fn params(&self) -> Work {
        let device = self.values.val().device();
        let dtype = if self.f64_algebra && device.supports_dtype(DType::F64) {
            DType::F64
        } else {
            self.values.val().dtype()
        };
        Work {
            values: self.values.val().cast(dtype),
            log_beta: self.log_beta.val().cast(dtype),
            log_lambda: self.log_lambda.val().cast(dtype),
            inducing: self.inducing.val().cast(dtype),
            active: self.active.val().cast(dtype),
            dtype,
            factorisation: self.factorisation,
        }
    }
}

/// [`GpVr`]'s parameter values for one pass, cast to the float type of the algebra (the casts are
/// differentiable, so gradients reach the parameters in their own type).
struct Work {
    values: Tensor<1>,
    log_beta: Tensor<1>,
    log_lambda: Tensor<1>,
    inducing: Tensor<2>,
    active: Tensor<1>,
    dtype: DType,
    factorisation: Factorisation,
}

impl Work {
    /// exp(-sum_i lambda_i (x_i - u_i)^2) of every row x of `features` `[n, d]` against every
    /// supporting input u, with inactive columns zeroed: `[n, m]`.
    ///
    /// Squared distances by x^2.lambda + u^2.lambda - 2 x.(lambda u) (matmuls instead of an
    /// `[n, m, d]` tensor); their rounding only perturbs f slightly, unlike in K_uu where it could
    /// break definiteness. The features and the inputs are constants, so lambda enters only through
    /// matmuls against them and the backward pass has no `[n, d]`-sized elementwise work.
    fn unit_cross_kernel(&self, features: Tensor<2>) -> Tensor<2> {
        let m = self.inducing.dims()[0];
        let d = features.dims()[1];
        let lambda = self.log_lambda.clone().exp().reshape([d, 1]);
        let u = self.inducing.clone();
        let xx = features.clone().square().matmul(lambda.clone());
        let uu = u.clone().square().matmul(lambda.clone()).reshape([1, m]);
        let weighted = u * lambda.reshape([1, d]);
        let d2 = xx + uu - features.matmul(weighted.transpose()).mul_scalar(2.0);
        d2.clamp_min(0.0).neg().exp() * self.active.clone().reshape([1, m])
    }

    /// exp(-D_uu) + jitter I on the active block, identity on the inactive rows: `[m, m]`.
    ///
    /// Differences by broadcasting, so the diagonal and duplicated inputs give exact zeros and the
    /// matrix stays symmetric positive semi-definite before the jitter.
    fn unit_kernel_uu(&self, jitter: f64) -> Tensor<2> {
        let u = self.inducing.clone();
        let [m, d] = u.dims();
        // The squared differences depend on the frozen inputs only (no graph); weighting them by
        // lambda is one matmul, whose backward is a matmul too (a broadcast product would need a
        // reduction over m x m x d in the backward pass).
        let diff = u.clone().unsqueeze_dim::<3>(1) - u.unsqueeze_dim::<3>(0);
        let squares = diff.square().reshape([m * m, d]);
        let lambda = self.log_lambda.clone().exp().reshape([d, 1]);
        let k = squares.matmul(lambda).reshape([m, m]).neg().exp();
        let active = self.active.clone();
        let outer = active.clone().reshape([m, 1]) * active.clone().reshape([1, m]);
        let diagonal = active.clone().mul_scalar(jitter) + active.neg().add_scalar(1.0);
        let eye = Tensor::<2>::eye(m, &k.device()).cast(self.dtype);
        k * outer + eye * diagonal.reshape([1, m])
    }

    /// The learned vector with inactive entries zeroed: `[m]`.
    fn values(&self) -> Tensor<1> {
        self.values.clone() * self.active.clone()
    }

    /// The Cholesky factor of `unit_kernel_uu`, with the forward substitutions of `rows`
    /// (`[r_i, m]` each) as its extra rows, in order.
    fn factor(&self, jitter: f64, rows: Vec<Tensor<2>>) -> AugmentedFactor {
        let mut blocks = vec![self.unit_kernel_uu(jitter)];
        blocks.extend(rows);
        cholesky_augmented_by(Tensor::cat(blocks, 0), jitter, self.factorisation)
    }
}

fn read<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.into_data().iter::<f64>().collect()
}
