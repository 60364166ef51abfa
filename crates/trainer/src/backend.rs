//! Choosing the burn device from `[backend]`.

use burn::tensor::Device;

use crate::config::BackendConfig;
use crate::error::TrainError;

/// The device names this build accepts.
pub fn device_names() -> Vec<&'static str> {
    let mut names = vec!["flex", "ndarray"];
    if cfg!(feature = "wgpu") {
        names.push("wgpu");
    }
    if cfg!(feature = "cuda") {
        names.push("cuda");
    }
    names
}

/// `Ok` when this build offers the device `name` ([`device_names`]); otherwise a message that
/// lists the ones it offers and, for `wgpu` and `cuda`, the cargo feature to rebuild with.
pub fn check_device_name(name: &str) -> Result<(), String> {
    if device_names().contains(&name) {
        return Ok(());
    }
    let hint = match name {
        "wgpu" | "cuda" => format!(" (rebuild with `cargo build --release --features {name}`)"),
        _ => String::new(),
    };
    Err(format!(
        "unknown device `{name}`: this build offers {}{hint}",
        device_names().join(", ")
    ))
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
    check_device_name(&config.device).map_err(TrainError::Invalid)?;
    if config.threads > 0 {
        // The global pool can be set once per process; a second request keeps the first.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .build_global();
    }
    Ok(match config.device.as_str() {
        // Deprecated upstream in favour of flex, but still selectable for comparison.
        #[allow(deprecated)]
        "ndarray" => Device::ndarray(),
        #[cfg(feature = "wgpu")]
        "wgpu" => Device::wgpu(burn::tensor::DeviceKind::DefaultDevice),
        #[cfg(feature = "cuda")]
        "cuda" => Device::cuda(0),
        _ => Device::flex(),
    })
}
