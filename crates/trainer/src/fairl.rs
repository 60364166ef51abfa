//! FAIRL (Li & Burdick): minibatch maximum likelihood of the observed pairs through the closed-form
//! Q of a VR function.

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::Tensor;
use fairl_mdp::Step;
use fairl_model::batch::{BatchBuilder, PairBatch};
use fairl_model::{graph, Extraction, VrFunction};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::method::Method;
use crate::session::Session;

/// How many pairs one inference forward pass takes.
pub const EVAL_CHUNK: usize = 8192;

/// The order of the training pairs in `epoch`: a function of (seed, epoch) alone, so a resumed run
/// sees exactly the minibatches of an uninterrupted one.
pub fn epoch_order(pairs: usize, seed: u64, epoch: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..pairs).collect();
    let stream = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (epoch as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(stream));
    order
}

/// FAIRL over a [`Session`].
pub struct Fairl<'a> {
    session: &'a Session,
    /// The feature table on the training (autodiff) device and on the inference device.
    table_ad: Tensor<2>,
    table: Tensor<2>,
    builder: BatchBuilder,
    batch_size: usize,
    learning_rate: f64,
    seed: u64,
    /// 1 / training pairs: the per-pair share of the family's log-prior.
    prior_scale: f64,
    /// The whole training set as one batch, built once, when a batch holds all the pairs (the
    /// order of pairs inside a batch does not change its gradient).
    full_batch: Option<PairBatch>,
}

impl<'a> Fairl<'a> {
    pub fn new(session: &'a Session, train: &TrainConfig) -> Self {
        Self {
            table_ad: session.table(&session.ad),
            table: session.table(&session.device),
            builder: BatchBuilder::new(session.states()),
            batch_size: train.batch_size,
            learning_rate: train.learning_rate,
            seed: train.seed,
            prior_scale: 1.0 / session.train_pairs.len() as f64,
            full_batch: None,
            session,
        }
    }
}

impl Method for Fairl<'_> {
    fn train_epoch(
        &mut self,
        mut model: VrFunction,
        optim: &mut ModuleOptimizer,
        epoch: usize,
    ) -> Result<(VrFunction, f64), TrainError> {
        let s = self.session;
        let transitions = &s.dataset.mdp.transitions;
        if self.batch_size >= s.train_pairs.len() {
            let batch = self.full_batch.get_or_insert_with(|| {
                PairBatch::new(&self.builder.build(transitions, &s.train_pairs), &s.ad)
            });
            let (loss, nll) =
                graph::loss_and_nll(&model, &self.table_ad, batch, s.motion, self.prior_scale);
            let (value, nll) = (loss.clone().into_scalar::<f64>(), nll.into_scalar::<f64>());
            if !value.is_finite() {
                return Err(TrainError::Diverged { epoch, loss: value });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            return Ok((optim.step(self.learning_rate, model, grads), nll));
        }
        let order = epoch_order(s.train_pairs.len(), self.seed, epoch);
        let mut total = 0.0;
        let mut pairs: Vec<Step> = Vec::with_capacity(self.batch_size);
        for chunk in order.chunks(self.batch_size) {
            pairs.clear();
            pairs.extend(chunk.iter().map(|&i| s.train_pairs[i]));
            let batch = PairBatch::new(&self.builder.build(transitions, &pairs), &s.ad);
            let (loss, nll) =
                graph::loss_and_nll(&model, &self.table_ad, &batch, s.motion, self.prior_scale);
            let (value, nll) = (loss.clone().into_scalar::<f64>(), nll.into_scalar::<f64>());
            if !value.is_finite() {
                return Err(TrainError::Diverged { epoch, loss: value });
            }
            // Report the likelihood alone; the prior is in the gradient, not in the figure.
            total += nll * pairs.len() as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(self.learning_rate, model, grads);
        }
        Ok((model, total / s.train_pairs.len() as f64))
    }

    fn nll(&mut self, model: &VrFunction, pairs: &[Step]) -> f64 {
        let s = self.session;
        if pairs.is_empty() {
            return f64::NAN;
        }
        let mut total = 0.0;
        for chunk in pairs.chunks(EVAL_CHUNK) {
            let data = self.builder.build(&s.dataset.mdp.transitions, chunk);
            let batch = PairBatch::new(&data, &s.device);
            let ll = graph::log_likelihood(model, &self.table, &batch, s.motion).sum();
            total -= ll.into_scalar::<f64>();
        }
        total / pairs.len() as f64
    }

    fn extract(&mut self, model: &VrFunction) -> Extraction {
        let s = self.session;
        fairl_model::extract(
            model,
            &s.dataset.features,
            &s.dataset.mdp.transitions,
            s.gamma,
            s.backup,
            &s.device,
            fairl_model::extract::DEFAULT_CHUNK,
        )
    }
}
