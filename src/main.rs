//! The gpurt binary: the process's environment set up before any thread exists, then the command line (`cli`).

mod cli;

use std::process::ExitCode;

/// Headless, Mesa's implicit device-selection Vulkan layer connects to Wayland and X11 while
/// adapters are enumerated, only to pick the display's GPU, and libwayland prints "error:
/// XDG_RUNTIME_DIR is invalid or not set" twice. With no display and no explicit
/// `MESA_VK_DEVICE_SELECT`, turn the layer off (its documented `NODEVICE_SELECT=1`): wgpu's own
/// adapter choice (`WGPU_ADAPTER_NAME`, `WGPU_POWER_PREF`) applies either way.
fn quiet_headless_vulkan_layers() {
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if !["NODEVICE_SELECT", "MESA_VK_DEVICE_SELECT", "WAYLAND_DISPLAY", "DISPLAY"].iter().any(|k| set(k)) {
        // Before any thread exists: nothing else reads the environment concurrently.
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// lavapipe (llvmpipe) reads `LP_NATIVE_VECTOR_WIDTH` when it loads. On AVX2 it defaults to 256
/// bits (8 lanes); since Mesa 24.1 every storage-buffer load at a per-lane address is unrolled
/// per lane, so 4 lanes compile the kernel in about half the time (showcase, Mesa 25.0.7: 2.3 s
/// → 1.2 s cold) and trace it as fast (BENCHMARKS.md, "Today's lavapipe"). A user's own value
/// stands; other drivers ignore the variable.
fn narrow_lavapipe_vectors() {
    if std::env::var_os("LP_NATIVE_VECTOR_WIDTH").is_none() {
        // Before any thread exists: nothing else reads the environment concurrently.
        std::env::set_var("LP_NATIVE_VECTOR_WIDTH", "128");
    }
}

fn main() -> ExitCode {
    quiet_headless_vulkan_layers();
    narrow_lavapipe_vectors();
    cli::main()
}
