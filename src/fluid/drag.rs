//! Drag laws: the Stokes drag 3 pi mu d (u - v) times a voidage correction
//! f(eps, Re) chosen by the case, with u the interstitial fluid velocity.
//!
//! In the volume-averaged model used here (the particle also feels
//! -V_p grad p, "model A"), batch settling of a homogeneous suspension at
//! zero volume flux gives v / v_t = eps^2 / f(eps): plain Stokes drag
//! settles as eps^2, Di Felice's correction as eps^(1 + chi) ~ eps^4.7,
//! close to Richardson–Zaki's eps^4.65 (docs/verification.md, hindered settling).
//! Sources are cross-checked in docs/model.md.

pub use crate::case::DragLaw;

/// The closures of the laws the case names.
impl DragLaw {
    /// Correction factor f at porosity `eps` and particle Reynolds number
    /// `re` = rho d eps |u - v| / mu.
    #[inline]
    pub fn factor(self, eps: f64, re: f64) -> f64 {
        let eps = eps.clamp(1e-3, 1.0);
        match self {
            DragLaw::Stokes => 1.0,
            DragLaw::DiFelice => {
                let log_re = re.max(1e-12).log10();
                let chi = 3.7 - 0.65 * (-(1.5 - log_re).powi(2) / 2.0).exp();
                eps.powf(1.0 - chi)
            }
            DragLaw::CarmanKozeny => (10.0 * (1.0 - eps) / eps).max(eps.powf(-2.65)),
        }
    }

    /// Whether the factor depends on the Reynolds number.
    pub fn needs_reynolds(self) -> bool {
        self == DragLaw::DiFelice
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published values: Di Felice's chi -> 3.7 at low Re (f = eps^-2.7),
    /// chi(Re = 1) = 3.7 - 0.65 e^-1.125 = 3.489; Carman–Kozeny at eps = 0.4
    /// gives f = 15 (dp/L = 180 mu U (1-eps)^2/(eps^3 d^2) per particle);
    /// the dense law is continuous where its branches meet.
    #[test]
    fn factors_match_the_published_closures() {
        assert_eq!(DragLaw::Stokes.factor(0.5, 1.0), 1.0);
        let f = DragLaw::DiFelice.factor(0.6, 1e-6);
        assert!((f / 0.6f64.powf(-2.7) - 1.0).abs() < 1e-6);
        let chi: f64 = 3.7 - 0.65 * (-1.125f64).exp();
        assert!((DragLaw::DiFelice.factor(0.6, 1.0) / 0.6f64.powf(1.0 - chi) - 1.0).abs() < 1e-14);
        assert!((chi - 3.489).abs() < 1e-3);
        assert!((DragLaw::CarmanKozeny.factor(0.4, 0.0) - 15.0).abs() < 1e-12);
        let gap = |e: f64| 10.0 * (1.0 - e) / e - e.powf(-2.65);
        let (mut lo, mut hi) = (0.8, 0.95);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if gap(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        assert!((0.87..0.88).contains(&lo), "branches meet at {lo}");
        let jump = DragLaw::CarmanKozeny.factor(lo - 1e-9, 0.0) - DragLaw::CarmanKozeny.factor(lo + 1e-9, 0.0);
        assert!(jump.abs() < 1e-7, "jump {jump}");
        assert!((DragLaw::CarmanKozeny.factor(0.95, 0.0) - 0.95f64.powf(-2.65)).abs() < 1e-14);
    }
}
