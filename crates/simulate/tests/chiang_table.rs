//! Physics of the tabulated Chiang fiber: white furnace in both senses, symmetries, absorption.

use filum_core::check::{self, CheckReport};
use filum_core::Grid;
use filum_simulate::{tabulate_chiang, ChiangFiber, ChiangParams, Quadrature};

fn table(p: ChiangParams, res: f64) -> filum_core::Table {
    let fiber = ChiangFiber::new(p).unwrap();
    tabulate_chiang(
        &fiber,
        Grid::from_res_deg(res).unwrap(),
        Quadrature::default(),
        &|_| {},
    )
    .unwrap()
}

fn print_rows(name: &str, r: &CheckReport) {
    eprintln!("{name}: albedo {:?}", r.albedo);
    for (i, t) in r.theta_deg.iter().enumerate() {
        eprintln!(
            "  theta {t:6.1}: albedo {:.4}  furnace {:.4}",
            r.albedo_by_theta_i[i], r.furnace_by_theta_o[i]
        );
    }
    eprintln!(
        "  reciprocity_nrmse {:.4}, mirror_nrmse {:.2e}",
        r.reciprocity_nrmse, r.mirror_nrmse
    );
}

#[test]
fn white_furnace_both_senses() {
    for &(bm, bn) in &[(0.3, 0.3), (0.2, 0.6), (0.5, 0.3)] {
        let t = table(
            ChiangParams {
                beta_m: bm,
                beta_n: bn,
                ..Default::default()
            },
            10.0,
        );
        let r = check::check(&t);
        print_rows(&format!("beta_m {bm} beta_n {bn}"), &r);
        for (i, &th) in r.theta_deg.iter().enumerate() {
            if (30.0..=150.0).contains(&th) {
                let (a, f) = (r.albedo_by_theta_i[i], r.furnace_by_theta_o[i]);
                assert!(
                    (a - 1.0).abs() < 0.05,
                    "beta_m {bm} beta_n {bn} theta {th}: albedo {a}"
                );
                assert!(
                    (f - 1.0).abs() < 0.05,
                    "beta_m {bm} beta_n {bn} theta {th}: furnace {f}"
                );
            }
        }
        assert_eq!(r.nan_cells + r.negative_cells, 0);
    }
}
