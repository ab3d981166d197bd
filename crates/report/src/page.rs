//! The static HTML page of a demo folder: `index.html`, the pictures under `img/` and the
//! figures as `data.json`, needing no server and no network.
//!
//! It reads the folder's [`DEMO_JSON`] back into the demo's own [`DemoReport`] type, so a
//! figure renamed in the demo cannot silently go missing from the page. Every figure carries
//! its numbers and the command that produced it; without a demo report, every section says
//! which command fills it.

use crate::demo::{DemoReport, DEMO_JSON};
use filum_core::{file, Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What [`write()`] wrote (the `--json` report of `filum report`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PageReport {
    /// The page.
    pub index: PathBuf,
    /// The figures beside it.
    pub data: PathBuf,
    /// The pictures copied under `img/`.
    pub images: Vec<PathBuf>,
    /// Pictures the report names but the folder lacks.
    pub missing_images: Vec<String>,
    /// Whether the folder held a demo report.
    pub demo_found: bool,
}

/// HTML-escapes text.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number with `d` decimals, or a dash where there is none.
fn num(v: Option<f64>, d: usize) -> String {
    v.map_or_else(|| "&mdash;".to_string(), |x| format!("{x:.d$}"))
}

/// A number in scientific notation.
fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

struct Page {
    from: PathBuf,
    out: PathBuf,
    html: String,
    images: Vec<PathBuf>,
    missing: Vec<String>,
}

impl Page {
    /// Finds a picture the demo named (as given, or by name inside the demo's folder).
    fn locate(&self, p: &str) -> Option<PathBuf> {
        let given = Path::new(p);
        if given.is_file() {
            return Some(given.to_path_buf());
        }
        let comps: Vec<_> = given.components().collect();
        for k in 1..=comps.len().min(3) {
            let tail: PathBuf = comps[comps.len() - k..].iter().collect();
            let c = self.from.join(tail);
            if c.is_file() {
                return Some(c);
            }
        }
        None
    }

    /// A figure: the picture copied under img/, its caption and the command behind it.
    fn figure(&mut self, path: &Path, caption: &str, command: &str) -> Result<()> {
        let Some(src) = path.to_str().and_then(|p| self.locate(p)) else {
            self.missing.push(path.display().to_string());
            let _ = write!(
                self.html,
                "<p class=missing>Picture {} not found in {}: run <code>{}</code>.</p>",
                esc(&path.display().to_string()),
                esc(&self.from.display().to_string()),
                esc(command)
            );
            return Ok(());
        };
        let rel = src.strip_prefix(&self.from).unwrap_or(&src);
        let name: String = rel
            .to_string_lossy()
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let dest = self.out.join("img").join(&name);
        let bytes = std::fs::read(&src).map_err(|e| Error::io(&src, e))?;
        file::atomic_write(&dest, |w| std::io::Write::write_all(w, &bytes))?;
        self.images.push(dest);
        let _ = write!(
            self.html,
            "<figure><img src=\"img/{}\" alt=\"{}\"><figcaption>{}<br><code>{}</code></figcaption></figure>",
            esc(&name),
            esc(caption),
            caption,
            esc(command)
        );
        Ok(())
    }

    fn section(&mut self, title: &str, intro: &str) {
        let _ = write!(self.html, "<h2>{}</h2><p>{}</p>", esc(title), intro);
    }

    fn not_run(&mut self, what: &str, command: &str) {
        let _ = write!(
            self.html,
            "<p class=missing>{} has not run yet: <code>{}</code> fills this section.</p>",
            esc(what),
            esc(command)
        );
    }

    fn table(&mut self, head: &[&str], rows: &[Vec<String>]) {
        self.html.push_str("<table><tr>");
        for h in head {
            let _ = write!(self.html, "<th>{}</th>", esc(h));
        }
        self.html.push_str("</tr>");
        for r in rows {
            self.html.push_str("<tr>");
            for c in r {
                let _ = write!(self.html, "<td>{c}</td>");
            }
            self.html.push_str("</tr>");
        }
        self.html.push_str("</table>");
    }
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222;\
line-height:1.4}h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:2em}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;\
text-align:right}th{background:#f3f3f3}td:first-child{text-align:left}\
figure{display:inline-block;margin:0.5em;vertical-align:top;max-width:520px}\
img{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.85em;color:#444}\
code{background:#f5f5f5;padding:0 3px;font-size:0.9em}.missing{color:#a33}";

/// Reads the demo report of folder `from`, if it has one.
pub fn read_demo(from: &Path) -> Result<Option<DemoReport>> {
    let path = from.join(DEMO_JSON);
    if !path.is_file() {
        return Ok(None);
    }
    let bytes = file::read_input(&path, 1 << 28, "demo figures")?;
    serde_json::from_slice(&bytes).map(Some).map_err(|e| {
        Error::bad_file(
            &path,
            format!(
                "not the figures of this filum's demo ({e}); run `filum demo --out {}` again",
                from.display()
            ),
        )
    })
}

/// Writes the page of the demo folder `from` into the folder `output` (created if missing).
pub fn write(from: &Path, output: &Path) -> Result<PageReport> {
    if !from.is_dir() {
        return Err(Error::input(format!(
            "from = {}: not a folder; give the folder `filum demo --out DIR` wrote",
            from.display()
        )));
    }
    if output.exists() && !output.is_dir() {
        return Err(Error::input(format!(
            "output = {}: exists and is not a folder",
            output.display()
        )));
    }
    let data = read_demo(from)?;
    std::fs::create_dir_all(output.join("img")).map_err(|e| Error::io(output, e))?;
    let dir = from.display().to_string();
    let demo_cmd = format!("filum demo --out {dir}");
    let mut p = Page {
        from: from.to_path_buf(),
        out: output.to_path_buf(),
        html: String::new(),
        images: Vec::new(),
        missing: Vec::new(),
    };
    let _ = write!(
        p.html,
        "<!doctype html><html lang=en><head><meta charset=utf-8><title>filum report</title>\
         <style>{STYLE}</style></head><body><h1>filum report: {}</h1>\
         <p>Data-driven fiber appearance, from the built-in fiber presets to a rendered cloth. \
         Every figure below comes from <code>{}</code> (filum {}); its numbers are in \
         <a href=\"data.json\">data.json</a>.</p>",
        esc(&dir),
        esc(&demo_cmd),
        env!("CARGO_PKG_VERSION")
    );
    match &data {
        Some(d) => {
            let _ = write!(p.html, "<p>The demo ran in {:.0} s.</p>", d.seconds);
            simulate_section(&mut p, d);
            tables_section(&mut p, d)?;
            analyse_section(&mut p, d, &dir)?;
            compress_section(&mut p, d, &dir)?;
            recolour_section(&mut p, d)?;
            render_section(&mut p, d)?;
        }
        None => {
            for (title, what) in SECTIONS {
                p.section(title, "");
                p.not_run(what, &demo_cmd);
            }
        }
    }
    comparison_section(&mut p);
    p.html.push_str("</body></html>\n");
    let index = output.join("index.html");
    file::atomic_write(&index, |w| std::io::Write::write_all(w, p.html.as_bytes()))?;
    let data_out = output.join("data.json");
    let text = match &data {
        Some(d) => serde_json::to_vec_pretty(d),
        None => serde_json::to_vec_pretty(&serde_json::Value::Null),
    }
    .expect("JSON serialises");
    file::atomic_write(&data_out, |w| std::io::Write::write_all(w, &text))?;
    Ok(PageReport {
        index,
        data: data_out,
        images: p.images,
        missing_images: p.missing,
        demo_found: data.is_some(),
    })
}

/// The demo's sections and what fills each, for a folder without a demo report.
const SECTIONS: [(&str, &str); 6] = [
    (
        "1. Simulate: the virtual goniometer on every preset",
        "The simulation step",
    ),
    (
        "2. Tables: slices of the analytic reference fibers",
        "Tabulating the reference fibers",
    ),
    ("3. Analyse: spherical-harmonic levels", "The SH analysis"),
    ("4. Compress: Gaussian mixtures", "Fitting the mixtures"),
    (
        "5. Recolour: depths of shade without new simulations (the paper's Figure 3)",
        "The depth-of-shade study",
    ),
    (
        "6. Render: a cotton patch shaded by the compact model",
        "The render",
    ),
];

fn simulate_section(p: &mut Page, d: &DemoReport) {
    let sim_res = d.simulated.values().next().map_or(10.0, |s| s.res_deg);
    p.section(
        SECTIONS[0].0,
        &format!(
            "Monte Carlo light transport through each preset's explicit cross-section at \
             {sim_res} degrees, {} paths per incoming cell. Albedo + microfacet loss + lost \
             energy is 1 for a clear fiber (energy conservation); reciprocity and mirror are \
             within the table's own noise (split-half nrmse).",
            crate::demo::PRESET_SAMPLES
        ),
    );
    let rows: Vec<Vec<String>> = d
        .simulated
        .iter()
        .map(|(name, v)| {
            let (s, c) = (&v.simulation, &v.check);
            vec![
                esc(name),
                num(Some(v.dos), 1),
                num(Some(c.albedo.mean), 4),
                sci(s.microfacet_loss),
                sci(s.energy_lost),
                num(Some(s.split_half_nrmse), 3),
                num(Some(c.reciprocity_nrmse), 3),
                num(Some(c.mirror_nrmse), 3),
                num(Some(s.paths_per_s / 1e6), 2),
            ]
        })
        .collect();
    p.table(
        &[
            "preset",
            "DoS % owf",
            "albedo",
            "microfacet loss",
            "lost",
            "split-half nrmse",
            "reciprocity nrmse",
            "mirror nrmse",
            "M paths/s",
        ],
        &rows,
    );
    let _ = write!(
        p.html,
        "<p><code>filum simulate --fiber NAME --dos X --res {sim_res} --samples {} -o \
         NAME_sim.filum --json</code>, then <code>filum check NAME_sim.filum --json</code>.</p>",
        crate::demo::PRESET_SAMPLES
    );
}

fn tables_section(p: &mut Page, d: &DemoReport) -> Result<()> {
    p.section(
        SECTIONS[1].0,
        "The tabulated BCSDF f(wi, wo) of Chiang et al.'s fiber model, one outgoing slice per \
         incoming direction (theta from the fiber axis, 1/sr).",
    );
    for (name, f) in &d.reference {
        let c = &f.check;
        let _ = write!(
            p.html,
            "<h3>{}</h3><p>{}; {} bytes; albedo {} to {}; reciprocity nrmse {}, mirror nrmse \
             {}.</p>",
            esc(name),
            esc(&f.what),
            f.bytes,
            num(Some(c.albedo.min), 3),
            num(Some(c.albedo.max), 3),
            num(Some(c.reciprocity_nrmse), 4),
            num(Some(c.mirror_nrmse), 4)
        );
        for (s, t) in f.slices.iter().zip([30, 60, 90]) {
            p.figure(
                &s.output,
                &format!("{name}: slice at theta_i {t} degrees, phi_i 0"),
                &format!("filum slice {} --theta-i {t} -o PNG", f.table.display()),
            )?;
        }
    }
    Ok(())
}

fn analyse_section(p: &mut Page, d: &DemoReport, dir: &str) -> Result<()> {
    p.section(
        SECTIONS[2].0,
        "Relative error of the table's projection onto spherical harmonics up to each level: \
         how many levels a fiber needs.",
    );
    let level = |f: &crate::demo::ReferenceFiber, k: &str| {
        f.sh.levels_for_nrmse
            .get(k)
            .copied()
            .flatten()
            .map_or_else(|| "&mdash;".to_string(), |l| l.to_string())
    };
    let rows: Vec<Vec<String>> = d
        .reference
        .iter()
        .map(|(n, f)| vec![esc(n), level(f, "0.1"), level(f, "0.05")])
        .collect();
    p.table(&["fiber", "levels for nrmse 0.1", "for 0.05"], &rows);
    let names: Vec<String> = d
        .reference
        .keys()
        .map(|n| format!("{dir}/{n}.filum"))
        .collect();
    p.figure(
        &d.sh_plot,
        "SH error against levels",
        &format!("filum sh {} --plot sh_levels.png", names.join(" ")),
    )
}

fn compress_section(p: &mut Page, d: &DemoReport, dir: &str) -> Result<()> {
    p.section(
        SECTIONS[3].0,
        "8-component mixtures per incoming node fitted by weighted EM; storage against the \
         table and the error of the mixture against it.",
    );
    let rows: Vec<Vec<String>> = d
        .reference
        .iter()
        .map(|(n, f)| {
            let g = &f.gmm;
            vec![
                esc(n),
                f.bytes.to_string(),
                g.bytes.to_string(),
                num(Some(g.compression_ratio), 0),
                num(Some(g.errors.nrmse), 4),
                num(g.errors.edge_nrmse, 4),
            ]
        })
        .collect();
    p.table(
        &[
            "fiber",
            "table bytes",
            "model bytes",
            "smaller by",
            "nrmse",
            "edge nrmse",
        ],
        &rows,
    );
    for (n, f) in &d.reference {
        p.figure(
            &f.gmm.picture,
            &format!(
                "{n}: table against its mixture at theta_i 60 (nrmse {})",
                num(Some(f.gmm.errors.nrmse), 4)
            ),
            &format!(
                "filum fit {dir}/{n}.filum -k 8 -o {n}.gmm; filum compare {dir}/{n}.filum \
                 {n}.gmm --theta-i 60 --plot DIR"
            ),
        )?;
    }
    Ok(())
}

fn recolour_section(p: &mut Page, d: &DemoReport) -> Result<()> {
    p.section(
        SECTIONS[4].0,
        "Tables at new depths of shade from three anchors, interpolated in DoS, log DoS or \
         transmittance, and from one recolourable simulation; mean nrmse over the DoS that \
         are not anchors, against an independent sweep.",
    );
    let st = &d.recolour.study;
    let mut rows: Vec<Vec<String>> = st
        .spaces
        .iter()
        .map(|s| {
            vec![
                format!("three anchors, {}", esc(s.space.name())),
                num(Some(s.best_middle_anchor), 2),
                num(Some(s.best_mean_nrmse), 4),
            ]
        })
        .collect();
    if let Some(r) = &st.recolourable {
        rows.push(vec![
            "one recolourable simulation".into(),
            "&mdash;".into(),
            num(Some(r.mean_nrmse_non_anchor), 4),
        ]);
    }
    p.table(&["method", "best middle anchor % owf", "mean nrmse"], &rows);
    for pl in &d.recolour.plots {
        p.figure(
            pl,
            "Depth-of-shade study (polyester, 10 degrees)",
            "filum dos study SWEEP --reference REF --recolourable RECORD --plot DIR",
        )?;
    }
    Ok(())
}

fn render_section(p: &mut Page, d: &DemoReport) -> Result<()> {
    p.section(
        SECTIONS[5].0,
        "Path-traced cloth made of fibers, each shaded by the simulated cotton's mixture.",
    );
    let r = &d.render;
    let caption = format!(
        "cotton-patch: {} segments, {} spp in {:.1} s ({:.2} Mrays/s), mixture of {} bytes",
        r.scene.segments, r.render.spp, r.render.seconds, r.render.mrays_per_s, r.model_bytes
    );
    p.figure(
        &r.image,
        &caption,
        "filum render --scene cotton-patch --bcsdf cotton_sim.gmm -o cotton_patch.png",
    )
}

/// Not in the demo yet: the paper's Figure 1.
fn comparison_section(p: &mut Page) {
    p.section(
        "7. Equal-quality comparison (the paper's Figure 1)",
        "Uniform, table and mixture sampling rendered to the same error against a reference.",
    );
    p.not_run(
        "The equal-quality comparison",
        "filum render compare --scene cotton-patch --table T --model M --target-rel-mse 0.01 -o DIR",
    );
}
