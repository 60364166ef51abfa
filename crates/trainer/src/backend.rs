//! Choosing the burn device from `[backend]`.

use burn::tensor::Device;
use fairl_mdp::error::InvalidSetting;
use fairl_mdp::invalid;

use crate::config::{BackendConfig, DeviceName};
use crate::error::TrainError;

impl DeviceName {
    /// Every device name a config may give, whether or not this build offers it.
    pub const ALL: [DeviceName; 4] = [
        DeviceName::Flex,
        DeviceName::Ndarray,
        DeviceName::Wgpu,
        DeviceName::Cuda,
    ];

    /// The name a config gives (`flex`, `ndarray`, `wgpu`, `cuda`).
    pub fn name(self) -> &'static str {
        match self {
            DeviceName::Flex => "flex",
            DeviceName::Ndarray => "ndarray",
            DeviceName::Wgpu => "wgpu",
            DeviceName::Cuda => "cuda",
        }
    }

    /// Whether this build can run on the device (wgpu and cuda need their cargo features).
    pub fn is_built(self) -> bool {
        match self {
            DeviceName::Flex | DeviceName::Ndarray => true,
            DeviceName::Wgpu => cfg!(feature = "wgpu"),
            DeviceName::Cuda => cfg!(feature = "cuda"),
        }
    }

    /// `Ok` when this build offers the device; otherwise a message that lists the ones it offers
    /// and the cargo feature to rebuild with.
    pub fn check_built(self) -> Result<(), InvalidSetting> {
        if self.is_built() {
            return Ok(());
        }
        Err(invalid!(
            "device `{}` is not in this build, which offers {} (rebuild with `cargo build \
             --release --features {}`)",
            self.name(),
            device_names().join(", "),
            self.name()
        ))
    }
}

impl std::fmt::Display for DeviceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The device names this build offers.
pub fn device_names() -> Vec<&'static str> {
    DeviceName::ALL
        .into_iter()
        .filter(|d| d.is_built())
        .map(DeviceName::name)
        .collect()
}

/// The thread pool of `[backend] threads` (0: one thread per core) that a session runs in.
pub fn pool(config: &BackendConfig) -> Result<rayon::ThreadPool, TrainError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .thread_name(|i| format!("fairl-{i}"))
        .build()
        .map_err(|e| TrainError::Invalid(format!("[backend] threads: cannot start threads: {e}")))
}

/// The inference device of `[backend]` (call `.autodiff()` on it for training), with the CPU
/// thread count applied once per process to the global pool, for work outside a session's pool.
pub fn device(config: &BackendConfig) -> Result<Device, TrainError> {
    config
        .device
        .check_built()
        .map_err(|e| TrainError::Invalid(format!("backend.device: {e}")))?;
    if config.threads > 0 {
        // The global pool can be set once per process; a second request keeps the first.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .build_global();
    }
    Ok(match config.device {
        DeviceName::Flex => Device::flex(),
        // Deprecated upstream in favour of flex, but still selectable for comparison.
        #[allow(deprecated)]
        DeviceName::Ndarray => Device::ndarray(),
        #[cfg(feature = "wgpu")]
        DeviceName::Wgpu => Device::wgpu(burn::tensor::DeviceKind::DefaultDevice),
        #[cfg(feature = "cuda")]
        DeviceName::Cuda => Device::cuda(0),
        // Refused by check_built above.
        #[allow(unreachable_patterns)]
        _ => unreachable!("device {} is not in this build", config.device),
    })
}
