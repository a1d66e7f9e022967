//! The vector unit the evaluation kernel runs on, chosen when a [`Model`](crate::Model)
//! is built: the widest this CPU has.
//!
//! The kernel is one generic function ([`crate::fastmath::MulAdd`] says how it multiplies
//! and adds) compiled three times: for AVX-512 (eight lanes), for AVX2 (four), each with
//! fused multiply-adds, and portably (whatever the target's baseline has, multiply and
//! add rounded separately). The two FMA builds give the same bits: IEEE arithmetic does
//! not depend on the vector width. The portable build differs from them in the last
//! bits; every build stays within the bound documented in docs/model.md §4.10.

use serde::{Deserialize, Serialize};

/// A build of the evaluation kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Simd {
    /// The target's baseline instructions, no fused multiply-add.
    Portable,
    /// AVX2 with FMA: four lanes of f64.
    Avx2,
    /// AVX-512F with FMA: eight lanes of f64.
    Avx512,
}

impl Simd {
    /// Every build, narrowest first.
    pub const ALL: [Simd; 3] = [Simd::Portable, Simd::Avx2, Simd::Avx512];

    /// The widest build this CPU runs.
    pub fn detected() -> Simd {
        Simd::ALL.into_iter().rev().find(|s| s.supported()).unwrap_or(Simd::Portable)
    }

    /// Whether this CPU runs this build.
    pub fn supported(self) -> bool {
        match self {
            Simd::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The builds this CPU runs, narrowest first (always at least the portable one).
    pub fn available() -> Vec<Simd> {
        Simd::ALL.into_iter().filter(|s| s.supported()).collect()
    }

    /// The build asked for by the `SKYISLES_KERNEL` environment variable (`portable`,
    /// `avx2` or `avx512`), if it is set: the one variable the model reads, so that every
    /// process of a run (workers inherit it) and every front end honours it. A name that
    /// is not a build, or a build this CPU lacks, is an error naming the variable.
    pub fn requested() -> Result<Option<Simd>, String> {
        let Some(value) = std::env::var_os(KERNEL_VARIABLE) else { return Ok(None) };
        let value = value.to_string_lossy();
        let simd = Simd::ALL
            .into_iter()
            .find(|s| s.name() == value)
            .ok_or_else(|| format!("{value:?} is not a build of the kernel (portable, avx2 or avx512)"))?;
        if !simd.supported() {
            return Err(format!(
                "{}; it runs {}",
                Unsupported(simd),
                Simd::available().iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
            ));
        }
        Ok(Some(simd))
    }

    /// The next narrower build (`None` for the portable one).
    pub fn narrower(self) -> Option<Simd> {
        match self {
            Simd::Portable => None,
            Simd::Avx2 => Some(Simd::Portable),
            Simd::Avx512 => Some(Simd::Avx2),
        }
    }

    /// Its name: `portable`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Portable => "portable",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }
}

impl std::fmt::Display for Simd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The environment variable that forces a build of the kernel.
pub const KERNEL_VARIABLE: &str = "SKYISLES_KERNEL";

/// A build this CPU does not run was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("this CPU cannot run the {0} build of the evaluation kernel")]
pub struct Unsupported(pub Simd);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_detected_build_is_supported_and_the_widest() {
        let d = Simd::detected();
        assert!(d.supported());
        assert_eq!(Simd::available().last(), Some(&d));
        assert_eq!(Simd::available()[0], Simd::Portable);
    }
}
