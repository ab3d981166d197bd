//! Tracing in rounds to a target noise: the first round at or below the target ends the run,
//! the mean's noise is what one run of as many paths would have, and bad targets are refused.

use filum_core::{Grid, Source};
use filum_simulate::cross_section::{shapes, CrossSection};
use filum_simulate::goniometer::{assemble, simulate_cells, Setup};
use filum_simulate::rounds::{check_target, simulate_to_noise};
use filum_simulate::transport::Optics;

#[test]
fn rounds_stop_at_the_first_round_at_or_below_the_target() {
    let grid = Grid::from_res_deg(30.0).unwrap();
    let cs = CrossSection::new(shapes::ellipse(24.0, 16.0, 64), vec![]).unwrap();
    let o = Optics {
        alpha: 0.1,
        ..Optics::smooth(1.55, [0.0, 0.02, 0.04])
    };
    let setup = Setup::plain(&cs, &o, grid, 200, 4);
    let target = 0.06;
    let mut asked = Vec::new();
    let (part, out) = simulate_to_noise(
        &setup,
        target,
        None,
        &mut |r, n, e| asked.push((r, n, e)),
        &|_| {},
        None,
    )
    .unwrap();
    assert!(out.reached);
    let n = out.rounds.len();
    assert!(n >= 2, "{:?}", out.rounds);
    assert_eq!(asked.len(), n);
    // Each round is announced with its paths and the noise of the rounds before it.
    for (k, &(r, samples, noise)) in asked.iter().enumerate() {
        assert_eq!((r, samples), (k, out.rounds[k].samples));
        assert_eq!(
            noise,
            k.checked_sub(1).map(|j| out.rounds[j].split_half_nrmse)
        );
    }
    for r in &out.rounds[..n - 1] {
        assert!(r.split_half_nrmse > target, "went on after {r:?}");
    }
    let last = out.rounds.last().unwrap();
    assert!(last.split_half_nrmse <= target);
    let total = last.total_samples;
    assert_eq!(total, out.rounds.iter().map(|r| r.samples).sum::<u64>());
    assert_eq!(part.sums.paths, total * grid.cells() as u64);
    // One run of as many paths has the same noise, within the noise of the estimates.
    let one = Setup {
        samples: total,
        ..setup
    };
    let p1 = simulate_cells(&one, 0..grid.cells(), &|_| {}, None).unwrap();
    let e1 = p1.sums.report(grid.cells()).split_half_nrmse;
    let e = part.sums.report(grid.cells()).split_half_nrmse;
    assert!(
        (e - e1).abs() < 0.15 * e1,
        "rounds {e} against one run {e1}"
    );
    // The table is a table: the mean of the rounds, assembled as a single run is.
    let source = Source {
        kind: "simulated".into(),
        model: "test".into(),
        params: serde_json::Value::Null,
    };
    let (t, _) = assemble(setup.table_meta(source), vec![part]).unwrap();
    assert!(t.values().iter().all(|v| v.is_finite() && *v >= 0.0));
}

#[test]
fn bad_targets_are_refused_with_the_reason() {
    for t in [0.0, -0.1, f64::NAN, 1.5] {
        let e = check_target(t).unwrap_err().to_string();
        assert!(e.contains("target_noise = ") && e.contains("(0, 1)"), "{e}");
    }
    let e = check_target(1e-6).unwrap_err().to_string();
    assert!(e.contains("below"), "{e}");
    check_target(0.05).unwrap();
}
