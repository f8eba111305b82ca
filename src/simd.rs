//! SIMD detection: the one place that decides whether the AVX2 kernels may
//! run. Detection happens at run time, so one binary serves every x86-64
//! machine; the kernels give the same numbers to the bit as the scalar code.

/// Proof that this CPU runs AVX2. Only [`Avx2::detect`] creates one, so a
/// kernel that is handed one cannot be reached on a CPU without AVX2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx2 {
    _detected: (),
}

impl Avx2 {
    /// The proof, where this CPU has AVX2 (the detection is cached by the
    /// standard library).
    pub fn detect() -> Option<Avx2> {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2").then_some(Avx2 { _detected: () })
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            None
        }
    }
}
