//! The GPURT_* environment variables the binary reads: what each accepts, checked once at start so a typo is an error, not a silent default.

/// The longest `GPURT_GPU_TIMEOUT_S` (a day): anything longer is a hang, not a render.
pub const MAX_GPU_TIMEOUT_S: f64 = 86_400.0;

/// One variable: its name, what it accepts (for the message) and the check.
pub struct Var {
    pub name: &'static str,
    pub accepts: &'static str,
    pub valid: fn(&str) -> bool,
}

/// Every GPURT_* variable the binary reads (GPURT_NO_GPU, GPURT_BLESS and
/// GPURT_REQUIRE_RAY_QUERIES are the tests' own).
pub const VARS: &[Var] = &[
    Var { name: "GPURT_GPU_TIMEOUT_S", accepts: "seconds, a number in (0, 86400]", valid: |v| gpu_timeout_s(v).is_some() },
    Var { name: "GPURT_SHADER_CHECKS", accepts: "`bounds` or `all`", valid: |v| shader_checks(v).is_some() },
    Var { name: "GPURT_RAY_STACK", accepts: "`private` or `workgroup`", valid: |v| ray_stack(v).is_some() },
    Var {
        name: "GPURT_PIPELINE_CACHE",
        accepts: "`off` or `0` (to turn it off), `on` or `1`",
        valid: |v| pipeline_cache(v).is_some(),
    },
    Var { name: "GPURT_CACHE_DIR", accepts: "a folder", valid: |_| true },
];

/// A GPURT_* variable set to a value it does not accept.
#[derive(Debug, thiserror::Error)]
#[error("environment variable {name}={value:?}: must be {accepts}")]
pub struct EnvError {
    pub name: &'static str,
    pub value: String,
    pub accepts: &'static str,
}

/// Checks every variable in `VARS` that is set (and not empty).
pub fn check() -> Result<(), EnvError> {
    for var in VARS {
        let Some(raw) = std::env::var_os(var.name).filter(|v| !v.is_empty()) else { continue };
        let value = raw.to_string_lossy();
        if raw.to_str().is_none() || !(var.valid)(&value) {
            return Err(EnvError { name: var.name, value: value.into_owned(), accepts: var.accepts });
        }
    }
    Ok(())
}

/// `GPURT_GPU_TIMEOUT_S` as seconds, if it is a number in (0, `MAX_GPU_TIMEOUT_S`] (`inf` and
/// `nan` are not).
pub fn gpu_timeout_s(value: &str) -> Option<f64> {
    value.trim().parse::<f64>().ok().filter(|s| *s > 0.0 && *s <= MAX_GPU_TIMEOUT_S)
}

/// `GPURT_SHADER_CHECKS`: the runtime checks wgpu keeps, `bounds` or `all` (`gpu::render`).
pub fn shader_checks(value: &str) -> Option<ShaderChecks> {
    match value {
        "bounds" => Some(ShaderChecks::Bounds),
        "all" => Some(ShaderChecks::All),
        _ => None,
    }
}

/// What `GPURT_SHADER_CHECKS` keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShaderChecks {
    Bounds,
    All,
}

/// `GPURT_RAY_STACK`: Some(true) for `workgroup`, Some(false) for `private` (`gpu::render`).
pub fn ray_stack(value: &str) -> Option<bool> {
    match value {
        "workgroup" => Some(true),
        "private" => Some(false),
        _ => None,
    }
}

/// `GPURT_PIPELINE_CACHE`: Some(false) for `off`/`0`, Some(true) for `on`/`1`.
pub fn pipeline_cache(value: &str) -> Option<bool> {
    match value {
        "off" | "0" => Some(false),
        "on" | "1" => Some(true),
        _ => None,
    }
}

/// The variable `name` if set and not empty.
pub fn get(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_accepted_as_documented() {
        assert_eq!(gpu_timeout_s("300"), Some(300.0));
        assert_eq!(gpu_timeout_s("0.5"), Some(0.5));
        for bad in ["inf", "nan", "0", "-1", "1e30", "ten"] {
            assert_eq!(gpu_timeout_s(bad), None, "{bad}");
        }
        assert_eq!(pipeline_cache("off"), Some(false));
        assert_eq!(pipeline_cache("1"), Some(true));
        assert_eq!(pipeline_cache("no"), None);
        let names: Vec<&str> = VARS.iter().map(|v| v.name).collect();
        for name in ["GPURT_GPU_TIMEOUT_S", "GPURT_SHADER_CHECKS", "GPURT_RAY_STACK", "GPURT_PIPELINE_CACHE"] {
            assert!(names.contains(&name), "{name}");
        }
    }
}
