//! The tabulated BCSDF's sampler on real fiber tables (tabulated Chiang fibers): pbrt-v4's
//! chi-square test, sampling weights, pdf normalisation and sampling consistency, for both the
//! CDF sampler of the paper and the alias table.

use filum_core::{Bcsdf, BcsdfSample, Dir, Interp, Rgb, SampleError, SamplerKind, TabulatedBcsdf};
use filum_simulate::{ChiangFiber, ChiangParams};
use filum_testing::{chi_square, consistency, pdf_integral, sample_weights, sidak};

fn bcsdf(p: ChiangParams, res: f64, kind: SamplerKind, interp: Interp) -> TabulatedBcsdf {
    let fiber = ChiangFiber::new(p).unwrap();
    let t = fiber.table(res).unwrap();
    TabulatedBcsdf::new(t, kind, interp).unwrap()
}

fn dyed() -> ChiangParams {
    ChiangParams {
        beta_m: 0.25,
        beta_n: 0.4,
        alpha_deg: 2.0,
        sigma_a: [0.2, 0.6, 1.4],
        ..Default::default()
    }
}

fn incoming() -> [Dir; 3] {
    [
        Dir::from_degrees(35.0, 17.0),
        Dir::from_degrees(90.0, 200.0),
        Dir::from_degrees(128.0, 301.0),
    ]
}

#[test]
fn chi_square_table_samplers() {
    let tests = 2 * incoming().len();
    let alpha = sidak(0.01, tests);
    for kind in [SamplerKind::Cdf, SamplerKind::Alias] {
        let b = bcsdf(dyed(), 6.0, kind, Interp::Nearest);
        for wi in incoming() {
            let r = chi_square(&b, wi, 80, 160, 1_000_000, 7);
            eprintln!("{kind:?} wi {wi:?}: {r:?}");
            assert_eq!(r.failed_samples, 0);
            assert!(
                r.p_value > alpha,
                "{kind:?} {wi:?}: chi-square rejects the sampler: {r:?}"
            );
        }
    }
}

/// A table whose pdf() lies: the chi-square test must notice (so the test above can fail).
struct WrongPdf(TabulatedBcsdf, TabulatedBcsdf);
impl Bcsdf for WrongPdf {
    fn eval(&self, wi: Dir, wo: Dir) -> Rgb {
        self.0.eval(wi, wo)
    }
    fn sample(&self, wi: Dir, u: [f64; 3]) -> Result<BcsdfSample, SampleError> {
        self.0.sample(wi, u)
    }
    fn pdf(&self, wi: Dir, wo: Dir) -> f64 {
        self.1.pdf(wi, wo)
    }
    fn albedo(&self, wi: Dir) -> Rgb {
        self.0.albedo(wi)
    }
}

#[test]
fn chi_square_detects_a_wrong_pdf() {
    let a = bcsdf(dyed(), 6.0, SamplerKind::Cdf, Interp::Nearest);
    let b = bcsdf(
        ChiangParams {
            beta_m: 0.3,
            ..dyed()
        },
        6.0,
        SamplerKind::Cdf,
        Interp::Nearest,
    );
    let r = chi_square(
        &WrongPdf(a, b),
        Dir::from_degrees(60.0, 10.0),
        80,
        160,
        1_000_000,
        3,
    );
    assert!(r.p_value < 1e-6, "{r:?}");
}

#[test]
fn weights_pdfs_and_normalisation() {
    for kind in [SamplerKind::Cdf, SamplerKind::Alias] {
        for interp in [Interp::Nearest, Interp::Linear] {
            let b = bcsdf(dyed(), 10.0, kind, interp);
            for wi in incoming() {
                let (we, pe) = sample_weights(&b, wi, 20_000, 5);
                assert!(we < 1e-4, "{kind:?} {interp:?} {wi:?}: weight error {we}");
                assert!(pe < 1e-4, "{kind:?} {interp:?} {wi:?}: pdf error {pe}");
                let integral = pdf_integral(&b, wi, 180, 360);
                assert!(
                    (integral - 1.0).abs() < 1e-3,
                    "{kind:?} {wi:?}: pdf integrates to {integral}"
                );
            }
        }
    }
}

#[test]
fn importance_and_uniform_estimates_agree() {
    // A smooth test function of the outgoing direction.
    let g = |w: Dir| 1.0 + 0.5 * w.to_vec().x + 0.3 * w.to_vec().z * w.to_vec().z;
    for kind in [SamplerKind::Cdf, SamplerKind::Alias] {
        for interp in [Interp::Nearest, Interp::Linear] {
            let b = bcsdf(dyed(), 6.0, kind, interp);
            for wi in incoming() {
                let (is, un) = consistency(&b, wi, 400_000, 11, &g);
                assert!(
                    (is - un).abs() < 0.05 * un,
                    "{kind:?} {interp:?} {wi:?}: IS {is} vs uniform {un}"
                );
            }
        }
    }
}

#[test]
fn mean_weight_is_the_albedo() {
    let b = bcsdf(dyed(), 6.0, SamplerKind::Cdf, Interp::Nearest);
    for wi in incoming() {
        let (is, _) = consistency(&b, wi, 200_000, 2, &|_| 1.0);
        let a = b.albedo(wi).mean() as f64;
        assert!((is - a).abs() < 1e-3 * a, "{wi:?}: {is} vs albedo {a}");
    }
}
