//! What the simulator's integration tests share: the test fibers and a whole table run.

use filum_core::{Source, Table};
use filum_simulate::cross_section::{shapes, CrossSection};
use filum_simulate::goniometer::{assemble, simulate_cells, Setup, SimulationReport};

/// A round, a concave (kidney with a lumen) and a trilobal cross-section.
pub fn fibers() -> Vec<(&'static str, CrossSection)> {
    vec![
        ("circle", CrossSection::circle(20.0).unwrap()),
        (
            "kidney+lumen",
            CrossSection::new(
                shapes::kidney(24.0, 14.0, 0.3, 128),
                vec![shapes::ellipse(8.0, 2.0, 32)],
            )
            .unwrap(),
        ),
        (
            "trilobal",
            CrossSection::new(shapes::trilobal(12.0, 0.3, 128), vec![]).unwrap(),
        ),
    ]
}

/// The whole table of `setup` and its figures.
pub fn whole_table(setup: &Setup) -> (Table, SimulationReport) {
    let part = simulate_cells(setup, 0..setup.grid.cells(), &|_| {}, None).unwrap();
    let source = Source {
        kind: "simulated".into(),
        model: "test".into(),
        params: serde_json::Value::Null,
    };
    assemble(setup.table_meta(source), vec![part]).unwrap()
}
