//! Drag laws: the Stokes drag 3 pi mu d (u - v) times a correction
//! f(eps, Re) chosen by the case, with u the interstitial fluid velocity and
//! Re = rho d eps |u - v| / mu.
//!
//! In the volume-averaged model used here (the particle also feels
//! -V_p grad p, "model A"), batch settling of a homogeneous suspension at
//! zero volume flux gives v / v_t = eps^2 / f(eps): plain Stokes drag
//! settles as eps^2, Di Felice's correction as eps^(1 + chi) ~ eps^4.7,
//! close to Richardson–Zaki's eps^4.65 (docs/verification.md, hindered settling).
//! Every law is written in that model's form, the drag without the part
//! the mean pressure gradient carries; a law published for the total force
//! (pressure included) would need a factor eps. Sources are cross-checked
//! in docs/model.md.

pub use crate::case::DragLaw;

/// Di Felice's exponent chi(Re).
#[inline]
fn di_felice_chi(re: f64) -> f64 {
    let log_re = re.max(1e-12).log10();
    3.7 - 0.65 * (-(1.5 - log_re).powi(2) / 2.0).exp()
}

/// Dallavalle's C_d Re / 24 = (0.63 sqrt(Re) + 4.8)^2 / 24: Di Felice's
/// single-sphere drag over Stokes', 0.96 at Re -> 0.
#[inline]
fn dallavalle(re: f64) -> f64 {
    (0.63 * re.sqrt() + 4.8).powi(2) / 24.0
}

/// Wen & Yu's f: Schiller–Naumann's C_d Re / 24 (Newton's C_d = 0.44
/// above Re = 1000, where the two meet to 0.3 %) times eps^-2.65.
#[inline]
fn wen_yu(eps: f64, re: f64) -> f64 {
    let single = if re <= 1000.0 { 1.0 + 0.15 * re.powf(0.687) } else { 0.44 * re / 24.0 };
    single * eps.powf(-2.65)
}

/// Ergun's f: beta d^2 / (18 mu (1 - eps)) of Gidaspow's dense branch.
#[inline]
fn ergun(eps: f64, re: f64) -> f64 {
    (150.0 / 18.0) * (1.0 - eps) / eps + (1.75 / 18.0) * re / eps
}

/// Beetstra et al.'s F (eq. 17, drag over Stokes drag on the superficial
/// slip) times eps. The powers of Re are taken at Re >= 1e-12, where F1
/// has vanished (as Re^(1.16 + 2 phi)), so Re = 0 gives F0.
#[inline]
fn beetstra(eps: f64, re: f64) -> f64 {
    let phi = 1.0 - eps;
    let limited = re.max(1e-12);
    let f0 = 10.0 * phi / (eps * eps) + eps * eps * (1.0 + 1.5 * phi.sqrt());
    let f1 = 0.413 * re / (24.0 * eps * eps) * (1.0 / eps + 3.0 * phi * eps + 8.4 * limited.powf(-0.343))
        / (1.0 + 10f64.powf(3.0 * phi) * limited.powf(-(1.0 + 4.0 * phi) / 2.0));
    eps * (f0 + f1)
}

/// The closures of the laws the case names.
impl DragLaw {
    /// Correction factor f at porosity `eps` and particle Reynolds number
    /// `re` = rho d eps |u - v| / mu.
    #[inline]
    pub fn factor(self, eps: f64, re: f64) -> f64 {
        let eps = eps.clamp(1e-3, 1.0);
        match self {
            DragLaw::Stokes => 1.0,
            DragLaw::DiFelice => eps.powf(1.0 - di_felice_chi(re)),
            DragLaw::CarmanKozeny => (10.0 * (1.0 - eps) / eps).max(eps.powf(-2.65)),
            DragLaw::DiFeliceFull => dallavalle(re) * eps.powf(1.0 - di_felice_chi(re)),
            DragLaw::WenYu => wen_yu(eps, re),
            DragLaw::Gidaspow => {
                if eps <= 0.8 {
                    ergun(eps, re)
                } else {
                    wen_yu(eps, re)
                }
            }
            DragLaw::GidaspowBlend => {
                let w = 0.5 + (262.5 * (eps - 0.8)).atan() / std::f64::consts::PI;
                (1.0 - w) * ergun(eps, re) + w * wen_yu(eps, re)
            }
            DragLaw::Beetstra => beetstra(eps, re),
        }
    }

    /// Whether the factor depends on the Reynolds number.
    pub fn needs_reynolds(self) -> bool {
        !matches!(self, DragLaw::Stokes | DragLaw::CarmanKozeny)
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

    /// Di Felice in full has Dallavalle's C_d = (0.63 + 4.8 / sqrt(Re))^2:
    /// 29.4849 at Re = 1 and 4.61345 at Re = 10, so the Stokes-limit form is
    /// the full law over C_d Re / 24 = 1.2285 (23 % low) and 1.9223 (48 %
    /// low) there, and the full law tends to 0.96 x the Stokes-limit form as
    /// Re -> 0. CFDEMcoupling's DiFeliceDrag writes the force as
    /// C_d rho pi d^2 eps^(2 - chi) |u - v| (u - v) / 8 with Re = d eps |u - v| / nu.
    #[test]
    fn full_di_felice_has_dallavalle_drag_coefficient() {
        for (re, cd) in [(1.0, 29.4849), (10.0, 4.61345)] {
            for eps in [1.0, 0.7, 0.45] {
                let ratio = DragLaw::DiFeliceFull.factor(eps, re) / DragLaw::DiFelice.factor(eps, re);
                assert!((ratio / (cd * re / 24.0) - 1.0).abs() < 1e-5, "Re {re}, eps {eps}: {ratio}");
            }
        }
        let low = DragLaw::DiFeliceFull.factor(0.6, 1e-10) / DragLaw::DiFelice.factor(0.6, 1e-10);
        assert!((low / 0.96 - 1.0).abs() < 1e-4, "{low}");
        let (rho, nu, d, eps, slip) = (1000.0, 1e-6, 2e-4, 0.55f64, 0.03);
        let re = d * eps * slip / nu;
        let cd = (0.63 + 4.8 / re.sqrt()).powi(2);
        let chi = 3.7 - 0.65 * (-(1.5 - re.log10()).powi(2) / 2.0).exp();
        let force = 0.125 * cd * rho * std::f64::consts::PI * d * d * eps.powf(2.0 - chi) * slip * slip;
        let f = force / (3.0 * std::f64::consts::PI * rho * nu * d * slip);
        assert!((DragLaw::DiFeliceFull.factor(eps, re) / f - 1.0).abs() < 1e-12);
    }

    /// Wen & Yu as MFiX writes it (DRAG_WEN_YU: beta / eps_s =
    /// 3/4 C_d rho eps |u - v| eps^-2.65 / d per particle volume, C_d of
    /// Schiller–Naumann at Re = d |u - v| rho eps / mu, 0.44 above 1000);
    /// its Stokes limit is the dilute branch of `carman_kozeny`, and its
    /// two C_d meet at Re = 1000 to 0.4 %.
    #[test]
    fn wen_yu_matches_mfix_and_its_stokes_limit() {
        let (rho, mu, d) = (1000.0, 1e-3, 1e-4);
        for eps in [0.45f64, 0.8, 0.95, 1.0] {
            for slip in [1e-4, 0.05, 0.5, 30.0] {
                let re = d * slip * rho * eps / mu;
                let cd = if re <= 1000.0 { 24.0 / re * (1.0 + 0.15 * re.powf(0.687)) } else { 0.44 };
                let beta_per_solid = 0.75 * cd * slip * rho * eps * eps.powf(-2.65) / d;
                let f = beta_per_solid * d * d / (18.0 * mu);
                assert!((DragLaw::WenYu.factor(eps, re) / f - 1.0).abs() < 1e-12, "eps {eps}, Re {re}");
            }
            assert_eq!(DragLaw::WenYu.factor(eps, 0.0), eps.powf(-2.65));
        }
        assert_eq!(DragLaw::WenYu.factor(0.9, 0.0), DragLaw::CarmanKozeny.factor(0.9, 0.0));
        let jump = DragLaw::WenYu.factor(0.9, 1000.0 + 1e-9) / DragLaw::WenYu.factor(0.9, 1000.0) - 1.0;
        assert!(jump.abs() < 4e-3, "{jump}");
    }

    /// Gidaspow's dense branch is Ergun's equation: a fixed bed whose
    /// particles each feel 3 pi mu d f U / eps (superficial U, Re = rho d U
    /// / mu) has, in model A, dp/L = 18 mu (1 - eps) f U / (eps^2 d^2) =
    /// 150 mu U (1-eps)^2 / (eps^3 d^2) + 1.75 rho U^2 (1-eps) / (eps^3 d).
    /// The switch to Wen & Yu at eps = 0.8 jumps by -13.3 % in the Stokes
    /// limit (0.8^-2.65 / (25/3 x 0.25) = 0.8671); the blend is continuous,
    /// the mean of the branches at 0.8, within 1.3 % of the near branch at
    /// 0.7 and 0.9 and within 1 % of Ergun at eps <= 0.6.
    #[test]
    fn gidaspow_is_ergun_when_dense_and_wen_yu_when_dilute() {
        let (rho, mu, d) = (1000.0, 1e-3, 1e-4);
        for eps in [0.36f64, 0.476, 0.6, 0.8] {
            for speed in [1e-4, 0.01, 0.3, 3.0] {
                let re = rho * d * speed / mu;
                let phi = 1.0 - eps;
                let ergun = 150.0 * mu * speed * phi * phi / (eps.powi(3) * d * d)
                    + 1.75 * rho * speed * speed * phi / (eps.powi(3) * d);
                let gradient = |law: DragLaw| 18.0 * mu * phi * law.factor(eps, re) * speed / (eps * eps * d * d);
                assert!((gradient(DragLaw::Gidaspow) / ergun - 1.0).abs() < 1e-12, "eps {eps}, U {speed}");
                if eps <= 0.6 {
                    let blend = gradient(DragLaw::GidaspowBlend) / ergun - 1.0;
                    assert!(blend.abs() < 0.01, "blend, eps {eps}, U {speed}: {blend}");
                }
            }
        }
        for re in [0.0, 1.0, 50.0] {
            assert_eq!(DragLaw::Gidaspow.factor(0.85, re), DragLaw::WenYu.factor(0.85, re));
        }
        let jump = DragLaw::Gidaspow.factor(0.8 + 1e-12, 0.0) / DragLaw::Gidaspow.factor(0.8, 0.0);
        assert!((jump - 0.86707).abs() < 1e-4, "{jump}");
        let mean = 0.5 * (DragLaw::Gidaspow.factor(0.8, 5.0) + DragLaw::WenYu.factor(0.8, 5.0));
        assert!((DragLaw::GidaspowBlend.factor(0.8, 5.0) / mean - 1.0).abs() < 1e-12);
        for (eps, branch) in [(0.7, DragLaw::Gidaspow), (0.9, DragLaw::WenYu)] {
            let near = DragLaw::GidaspowBlend.factor(eps, 5.0) / branch.factor(eps, 5.0) - 1.0;
            assert!(near.abs() < 0.013, "eps {eps}: {near}");
        }
        let mut previous = DragLaw::GidaspowBlend.factor(0.79, 2.0);
        for k in 1..=2000 {
            let next = DragLaw::GidaspowBlend.factor(0.79 + 1e-5 * k as f64, 2.0);
            assert!((next / previous - 1.0).abs() < 1e-3, "a step at {}", 0.79 + 1e-5 * k as f64);
            previous = next;
        }
    }

    /// Beetstra et al.'s fit: F(phi, Re) at three points (computed from
    /// eq. 17 apart from this code: 2.49816 at phi = 0.1, Re = 1; 30.7416 at
    /// 0.4, 100; 149.098 at 0.5, 500), f = eps F; F -> 1 (Stokes) for a lone
    /// sphere at Re -> 0, and in beds as dense as eps = 0.36 and 0.4 at
    /// Re -> 0 within 1 % of Carman–Kozeny's 10 phi / eps^2 (van der Hoef
    /// et al. 2005). OpenFOAM's
    /// Beetstra gives CdRe = 24 eps F (f = CdRe / 24) and MFiX-Exa's BVK
    /// 18 mu eps F / d^2 per particle volume (f = that d^2 / 18 mu): the
    /// same f.
    #[test]
    fn beetstra_matches_its_fit_and_limits() {
        for (phi, re, big_f) in [(0.1, 1.0, 2.49816), (0.4, 100.0, 30.7416), (0.5, 500.0, 149.098)] {
            let eps = 1.0f64 - phi;
            let f = DragLaw::Beetstra.factor(eps, re);
            assert!((f / (eps * big_f) - 1.0).abs() < 1e-5, "phi {phi}, Re {re}: F = {}", f / eps);
        }
        assert_eq!(DragLaw::Beetstra.factor(1.0, 0.0), 1.0);
        for eps in [0.36f64, 0.4] {
            let phi = 1.0 - eps;
            let ratio = DragLaw::Beetstra.factor(eps, 0.0) / eps / (10.0 * phi / (eps * eps));
            assert!((ratio - 1.0).abs() < 0.01, "eps {eps}: {ratio}");
        }
        let low = DragLaw::Beetstra.factor(0.6, 1e-9) / DragLaw::Beetstra.factor(0.6, 0.0) - 1.0;
        assert!(low.abs() < 1e-6, "{low}");
    }
}
