//! `filum report`: one static HTML page from what `filum demo` wrote into a folder.
//!
//! The page needs no server and no network: `index.html`, the pictures under `img/` and the
//! figures as `data.json`, all in the report folder. Every figure carries its numbers and the
//! command that produced it; a section whose stage has not run says so, with the command that
//! would fill it.

use super::print_json;
use filum_core::{file, Error, Result};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `filum report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The folder `filum demo --out` wrote (its `demo.json` and pictures).
    #[arg(long)]
    pub from: PathBuf,
    /// The report folder (created if missing): index.html, img/, data.json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print one JSON object with what was written on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The demo's figures file in its folder.
pub const DEMO_JSON: &str = "demo.json";

/// HTML-escapes text.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A JSON number with `d` decimals, or a dash where it is absent.
fn num(v: &Value, d: usize) -> String {
    v.as_f64()
        .map_or_else(|| "&mdash;".to_string(), |x| format!("{x:.d$}"))
}

/// A JSON number in scientific notation.
fn sci(v: &Value) -> String {
    v.as_f64().map_or_else(
        || "&mdash;".to_string(),
        |x| {
            if x == 0.0 {
                "0".into()
            } else {
                format!("{x:.1e}")
            }
        },
    )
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
    fn figure(&mut self, path: &Value, caption: &str, command: &str) -> Result<()> {
        let Some(src) = path.as_str().and_then(|p| self.locate(p)) else {
            self.missing.push(path.to_string());
            let _ = write!(
                self.html,
                "<p class=missing>Picture {} not found in {}: run <code>{}</code>.</p>",
                esc(&path.to_string()),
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

/// Writes the report; returns what was written as JSON.
pub fn report(a: &Args) -> Result<Value> {
    if !a.from.is_dir() {
        return Err(Error::input(format!(
            "--from {}: not a folder; give the folder `filum demo --out DIR` wrote",
            a.from.display()
        )));
    }
    if a.output.exists() && !a.output.is_dir() {
        return Err(Error::input(format!(
            "-o {}: exists and is not a folder",
            a.output.display()
        )));
    }
    let data_path = a.from.join(DEMO_JSON);
    let data: Option<Value> = if data_path.is_file() {
        let bytes = file::read_input(&data_path, 1 << 28, "demo figures")?;
        Some(
            serde_json::from_slice(&bytes)
                .map_err(|e| Error::bad_file(&data_path, format!("not the demo's figures: {e}")))?,
        )
    } else {
        None
    };
    std::fs::create_dir_all(a.output.join("img")).map_err(|e| Error::io(&a.output, e))?;
    let dir = a.from.display().to_string();
    let demo_cmd = format!("filum demo --out {dir}");
    let mut p = Page {
        from: a.from.clone(),
        out: a.output.clone(),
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
    let empty = Value::Null;
    let d = data.as_ref().unwrap_or(&empty);
    if let Some(s) = d["seconds"].as_f64() {
        let _ = write!(p.html, "<p>The demo ran in {s:.0} s.</p>");
    }

    // 1. Simulate.
    let sim_res = d["simulated"]
        .as_object()
        .and_then(|m| m.values().next())
        .and_then(|v| v["simulate"]["res_deg"].as_f64())
        .unwrap_or(10.0);
    p.section(
        "1. Simulate: the virtual goniometer on every preset",
        &format!(
            "Monte Carlo light transport through each preset's explicit cross-section at \
             {sim_res} degrees, 1000 paths per incoming cell. Albedo + microfacet loss + lost \
             energy is 1 for a clear fiber (energy conservation); reciprocity and mirror are \
             within the table's own noise (split-half nrmse)."
        ),
    );
    match d["simulated"].as_object() {
        Some(sims) => {
            let rows: Vec<Vec<String>> = sims
                .iter()
                .map(|(name, v)| {
                    let (s, c) = (&v["simulate"], &v["check"]);
                    vec![
                        esc(name),
                        num(&s["dos"], 1),
                        num(&s["albedo"]["mean"], 4),
                        sci(&s["microfacet_loss"]),
                        sci(&s["energy_lost"]),
                        num(&s["split_half_nrmse"], 3),
                        num(&c["reciprocity_nrmse"], 3),
                        num(&c["mirror_nrmse"], 3),
                        num(&(s["paths_per_s"].as_f64().map(|x| x / 1e6).into()), 2),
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
                "<p><code>filum simulate --fiber NAME --dos X --res {sim_res} --samples 1000 -o \
                 NAME_sim.filum --json</code>, then <code>filum check NAME_sim.filum \
                 --json</code>.</p>"
            );
        }
        None => p.not_run("The simulation step", &demo_cmd),
    }

    // 2. Reference fibers: slices.
    p.section(
        "2. Tables: slices of the analytic reference fibers",
        "The tabulated BCSDF f(wi, wo) of Chiang et al.'s fiber model, one outgoing slice per \
         incoming direction (theta from the fiber axis, 1/sr).",
    );
    let fibers = ["clear", "dyed"];
    let mut any = false;
    for name in fibers {
        let f = &d[name];
        if f.is_null() {
            continue;
        }
        any = true;
        let table = f["table"].as_str().unwrap_or("TABLE").to_string();
        let _ = write!(
            p.html,
            "<h3>{}</h3><p>{} bytes; albedo {} to {}; reciprocity nrmse {}, mirror nrmse {}.</p>",
            esc(name),
            f["info"]["bytes"],
            num(&f["check"]["albedo"]["min"], 3),
            num(&f["check"]["albedo"]["max"], 3),
            num(&f["check"]["reciprocity_nrmse"], 4),
            num(&f["check"]["mirror_nrmse"], 4)
        );
        if let Some(slices) = f["slices"].as_array() {
            for (s, t) in slices.clone().iter().zip([30, 60, 90]) {
                p.figure(
                    s,
                    &format!("{name}: slice at theta_i {t} degrees, phi_i 0"),
                    &format!("filum slice {table} --theta-i {t} -o PNG"),
                )?;
            }
        }
    }
    if !any {
        p.not_run("Tabulating the reference fibers", &demo_cmd);
    }

    // 3. Analyse.
    p.section(
        "3. Analyse: spherical-harmonic levels",
        "Relative error of the table's projection onto spherical harmonics up to each level: \
         how many levels a fiber needs.",
    );
    let sh_cmd = format!("filum sh {dir}/clear.filum {dir}/dyed.filum --plot sh_levels.png");
    if fibers.iter().any(|n| !d[*n]["sh"].is_null()) {
        let rows: Vec<Vec<String>> = fibers
            .iter()
            .map(|n| {
                let s = &d[*n]["sh"];
                vec![
                    esc(n),
                    s["levels_for_nrmse"]["0.1"].to_string(),
                    s["levels_for_nrmse"]["0.05"].to_string(),
                ]
            })
            .collect();
        p.table(&["fiber", "levels for nrmse 0.1", "for 0.05"], &rows);
        p.figure(
            &Value::String(format!("{dir}/sh_levels.png")),
            "SH error against levels",
            &sh_cmd,
        )?;
    } else {
        p.not_run("The SH analysis", &sh_cmd);
    }

    // 4. Compress.
    p.section(
        "4. Compress: Gaussian mixtures",
        "8-component mixtures per incoming node fitted by weighted EM; storage against the \
         table and the error of the mixture against it.",
    );
    if fibers.iter().any(|n| !d[*n]["gmm"].is_null()) {
        let mut rows = Vec::new();
        for n in fibers {
            let g = &d[n]["gmm"];
            if g.is_null() {
                continue;
            }
            rows.push(vec![
                esc(n),
                d[n]["info"]["bytes"].to_string(),
                g["bytes"].to_string(),
                num(&g["compression_ratio"], 0),
                num(&g["errors"]["nrmse"], 4),
                num(&g["errors"]["edge_nrmse"], 4),
            ]);
        }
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
        for n in fibers {
            let g = d[n]["gmm"].clone();
            if !g.is_null() {
                p.figure(
                    &g["picture"],
                    &format!(
                        "{n}: table against its mixture at theta_i 60 (nrmse {})",
                        num(&g["errors"]["nrmse"], 4)
                    ),
                    &format!("filum fit {dir}/{n}.filum -k 8 -o {n}.gmm; filum compare {dir}/{n}.filum {n}.gmm --theta-i 60 --plot DIR"),
                )?;
            }
        }
    } else {
        p.not_run("Fitting the mixtures", &demo_cmd);
    }

    // 5. Recolour.
    p.section(
        "5. Recolour: depths of shade without new simulations (the paper's Figure 3)",
        "Tables at new depths of shade from three anchors, interpolated in DoS, log DoS or \
         transmittance, and from one recolourable simulation; mean nrmse over the DoS that \
         are not anchors, against an independent sweep.",
    );
    let rc = &d["recolour"];
    if rc.is_null() {
        p.not_run("The depth-of-shade study", &demo_cmd);
    } else {
        let st = &rc["study"];
        let mut rows: Vec<Vec<String>> = st["spaces"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|s| {
                        vec![
                            format!("three anchors, {}", esc(s["space"].as_str().unwrap_or("?"))),
                            num(&s["best_middle_anchor"], 2),
                            num(&s["best_mean_nrmse"], 4),
                        ]
                    })
                    .collect()
            })
            .unwrap_or_default();
        if !st["recolourable"].is_null() {
            rows.push(vec![
                "one recolourable simulation".into(),
                "&mdash;".into(),
                num(&st["recolourable"]["mean_nrmse_non_anchor"], 4),
            ]);
        }
        p.table(&["method", "best middle anchor % owf", "mean nrmse"], &rows);
        if let Some(plots) = rc["plots"].as_array() {
            for pl in plots.clone() {
                p.figure(
                    &pl,
                    "Depth-of-shade study (polyester, 10 degrees)",
                    "filum dos study SWEEP --reference REF --recolourable RECORD --plot DIR",
                )?;
            }
        }
    }

    // 6. Render.
    p.section(
        "6. Render: a cotton patch shaded by the compact model",
        "Path-traced cloth made of fibers, each shaded by the simulated cotton's mixture.",
    );
    let r = &d["render"];
    if r.is_null() {
        p.not_run("The render", &demo_cmd);
    } else {
        let caption = format!(
            "cotton-patch: {} segments, {} spp in {} s ({} Mrays/s), mixture of {} bytes",
            r["segments"],
            r["render"]["spp"],
            num(&r["render"]["seconds"], 1),
            num(&r["render"]["mrays_per_s"], 2),
            r["model_bytes"]
        );
        p.figure(
            &r["image"],
            &caption,
            "filum render --scene cotton-patch --bcsdf cotton_sim.gmm -o cotton_patch.png",
        )?;
    }

    // 7. Not in the demo yet.
    p.section(
        "7. Equal-quality comparison (the paper's Figure 1)",
        "Uniform, table and mixture sampling rendered to the same error against a reference.",
    );
    p.not_run(
        "The equal-quality comparison",
        "filum render compare --scene cotton-patch --table T --model M --target-rel-mse 0.01 -o DIR",
    );
    p.html.push_str("</body></html>\n");

    let index = a.output.join("index.html");
    file::atomic_write(&index, |w| std::io::Write::write_all(w, p.html.as_bytes()))?;
    let data_out = a.output.join("data.json");
    let text = serde_json::to_vec_pretty(d).expect("JSON serialises");
    file::atomic_write(&data_out, |w| std::io::Write::write_all(w, &text))?;
    Ok(serde_json::json!({
        "index": index,
        "data": data_out,
        "images": p.images,
        "missing_images": p.missing,
        "demo_found": data.is_some(),
    }))
}

/// Runs `filum report`.
pub fn run(a: Args) -> Result<()> {
    let v = report(&a)?;
    if a.json {
        print_json(&v);
    } else {
        println!(
            "wrote {} ({} pictures){}",
            a.output.join("index.html").display(),
            v["images"].as_array().map_or(0, |x| x.len()),
            if v["demo_found"] == true {
                String::new()
            } else {
                format!(
                    "; {} has no {DEMO_JSON}: run `filum demo --out {}` first",
                    a.from.display(),
                    a.from.display()
                )
            }
        );
    }
    Ok(())
}
