//! Defaults that depend on the driver, each chosen by what was measured faster on it (BENCHMARKS.md, "Today's lavapipe").

use crate::prepare::{CountsChoice, TablesChoice};
use crate::scene::AccelChoice;

/// Which kind of driver the defaults are chosen for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriverClass {
    /// Mesa's lavapipe before Mesa 23 (Debian 12's 22.3.6): traces 4–7× slower than today's and
    /// compiles 3–4× faster; uniform counts pay below `prepare::SPECIALISE_MIN`.
    OldLavapipe,
    /// lavapipe from Mesa 23 on (measured: 25.0.7, what Debian 13 and Ubuntu 24.04 ship):
    /// constant counts trace about 2× faster at the same compile time.
    Lavapipe,
    /// Any other adapter: the defaults measured on lavapipe's newer driver, until measured there.
    Other,
}

impl DriverClass {
    pub fn of(info: &wgpu::AdapterInfo) -> DriverClass {
        DriverClass::classify(&info.driver, &info.driver_info)
    }

    /// By the adapter's driver name and driver info ("llvmpipe", "Mesa 25.0.7 (LLVM 15.0.6)").
    pub fn classify(driver: &str, driver_info: &str) -> DriverClass {
        if driver != "llvmpipe" {
            return DriverClass::Other;
        }
        match mesa_version(driver_info) {
            Some((major, _)) if major < 23 => DriverClass::OldLavapipe,
            _ => DriverClass::Lavapipe,
        }
    }

    /// How `--stats-json` names it.
    pub fn name(self) -> &'static str {
        match self {
            DriverClass::OldLavapipe => "lavapipe before Mesa 23",
            DriverClass::Lavapipe => "lavapipe, Mesa 23 or later",
            DriverClass::Other => "other adapter",
        }
    }

    /// Pixel-samples from which `CountsChoice::Auto` makes the primitive counts pipeline constants.
    pub fn specialise_min(self) -> u64 {
        match self {
            DriverClass::OldLavapipe => crate::prepare::SPECIALISE_MIN,
            // Constants compile no slower than uniforms here (showcase: 2.05–2.54 s against
            // 2.25–2.59 s cold) and trace 2× faster, so they pay from the first sample.
            DriverClass::Lavapipe | DriverClass::Other => 0,
        }
    }
}

/// (major, minor) of "Mesa 25.0.7-2~bpo12+1 (LLVM 15.0.6)", as Vulkan drivers report it.
pub fn mesa_version(driver_info: &str) -> Option<(u32, u32)> {
    let rest = &driver_info[driver_info.find("Mesa ")? + 5..];
    let mut parts = rest.split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

/// Whether a render of `work` pixel-samples reads the primitive counts from `params` on this
/// driver (with a BVH always: its leaves are not loops over one kind).
pub fn uniform_counts(class: DriverClass, counts: CountsChoice, work: u64, bvh: bool) -> bool {
    match counts {
        _ if bvh => true,
        CountsChoice::Constant => false,
        CountsChoice::Uniform => true,
        CountsChoice::Auto => work < class.specialise_min(),
    }
}

/// Whether the small per-object tables are uniform arrays (`HAS_UNIFORM_SCENE`): on lavapipe,
/// where a uniform load at a per-lane address is one gather and a storage load a scalar load per
/// lane (since Mesa 24.1 unrolled: a branch per lane and component). Measured, showcase cold:
/// Mesa 25.0.7 compiles 30–40% faster and traces up to 25% faster; Mesa 22.3.6 compiles alike
/// and traces 16 spp 22–25% faster. Only when they fit (`fits`:
/// `encode::bindings::small_tables_fit`) and the device allows a 64 KiB uniform binding for each.
/// Other adapters keep storage (a GPU's constant cache serialises loads that differ between
/// lanes; not measured). `--scene-tables` overrides the driver (as far as the tables fit).
pub fn uniform_scene(class: DriverClass, limits: &wgpu::Limits, fits: bool, choice: TablesChoice) -> bool {
    let room = limits.max_uniform_buffer_binding_size as usize >= crate::encode::bindings::UNIFORM_TABLE_BYTES
        && limits.max_uniform_buffers_per_shader_stage as usize >= crate::encode::bindings::n_small_tables();
    let wanted = match choice {
        TablesChoice::Uniform => true,
        TablesChoice::Storage => false,
        TablesChoice::Auto => class != DriverClass::Other,
    };
    wanted && room && fits
}

/// Whether a render traces the driver's acceleration structure (`HAS_RAY_QUERY`) instead of
/// gpurt's BVH: `Hardware` wherever the device has ray queries (else an error naming the
/// adapter), `Software` never, `Auto` where it measured faster. On lavapipe (Mesa 25.0.7) the
/// software BVH traced every measured scene faster (BENCHMARKS.md, "Ray queries"); no other
/// adapter is measured yet, so `Auto` keeps the software path everywhere until one is.
/// Without bounded primitives there is nothing to accelerate.
pub fn ray_queries(
    (has_ray_queries, adapter): (bool, &str),
    choice: AccelChoice,
    bounded: bool,
) -> Result<bool, super::GpuError> {
    match choice {
        AccelChoice::Hardware if !has_ray_queries => Err(super::GpuError::NoRayQueries { adapter: adapter.to_string() }),
        AccelChoice::Hardware => Ok(bounded),
        AccelChoice::Software | AccelChoice::Auto => Ok(false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drivers_are_told_apart_by_what_they_report() {
        assert_eq!(mesa_version("Mesa 25.0.7-2~bpo12+1 (LLVM 15.0.6)"), Some((25, 0)));
        assert_eq!(mesa_version("Mesa 22.3.6 (LLVM 15.0.6)"), Some((22, 3)));
        assert_eq!(mesa_version("Mesa 24.2.8-1ubuntu1~24.04.1 (LLVM 19.1.1)"), Some((24, 2)));
        assert_eq!(mesa_version("555.42.02"), None);
        assert_eq!(DriverClass::classify("llvmpipe", "Mesa 22.3.6 (LLVM 15.0.6)"), DriverClass::OldLavapipe);
        assert_eq!(DriverClass::classify("llvmpipe", "Mesa 25.0.7-2~bpo12+1 (LLVM 15.0.6)"), DriverClass::Lavapipe);
        assert_eq!(DriverClass::classify("NVIDIA", "555.42.02"), DriverClass::Other);
    }

    #[test]
    fn counts_are_constant_where_they_pay_and_never_with_a_bvh() {
        let old = DriverClass::OldLavapipe;
        let min = crate::prepare::SPECIALISE_MIN;
        assert!(uniform_counts(old, CountsChoice::Auto, min - 1, false));
        assert!(!uniform_counts(old, CountsChoice::Auto, min, false));
        assert!(!uniform_counts(DriverClass::Lavapipe, CountsChoice::Auto, 1, false));
        assert!(uniform_counts(DriverClass::Lavapipe, CountsChoice::Uniform, 1 << 30, false));
        assert!(!uniform_counts(old, CountsChoice::Constant, 1, false));
        assert!(uniform_counts(DriverClass::Lavapipe, CountsChoice::Constant, 1, true));
    }

    #[test]
    fn small_tables_are_uniform_on_new_lavapipe_when_they_fit() {
        let limits = wgpu::Limits::default();
        let auto = TablesChoice::Auto;
        assert!(uniform_scene(DriverClass::Lavapipe, &limits, true, auto));
        assert!(!uniform_scene(DriverClass::Lavapipe, &limits, false, auto));
        assert!(!uniform_scene(DriverClass::Lavapipe, &limits, false, TablesChoice::Uniform));
        assert!(!uniform_scene(DriverClass::Lavapipe, &limits, true, TablesChoice::Storage));
        assert!(uniform_scene(DriverClass::OldLavapipe, &limits, true, auto));
        assert!(!uniform_scene(DriverClass::Other, &limits, true, auto));
        assert!(uniform_scene(DriverClass::Other, &limits, true, TablesChoice::Uniform));
        let small = wgpu::Limits::downlevel_webgl2_defaults();
        assert!(!uniform_scene(DriverClass::Lavapipe, &small, true, TablesChoice::Uniform));
    }

    #[test]
    fn ray_queries_run_where_asked_and_present() {
        assert!(ray_queries((true, "a"), AccelChoice::Hardware, true).unwrap());
        assert!(!ray_queries((true, "a"), AccelChoice::Hardware, false).unwrap(), "nothing bounded");
        assert!(!ray_queries((true, "a"), AccelChoice::Software, true).unwrap());
        assert!(!ray_queries((true, "a"), AccelChoice::Auto, true).unwrap());
        let e = ray_queries((false, "llvmpipe (Vulkan, Cpu)"), AccelChoice::Hardware, true).unwrap_err();
        assert!(e.to_string().contains("llvmpipe (Vulkan, Cpu) does not have"), "{e}");
        assert!(!ray_queries((false, "a"), AccelChoice::Auto, true).unwrap());
    }
}
