//! The figure check of the browser test (issue 21, item 2) on small hand-made figures: a clean
//! one passes, and each deliberately broken one fails on exactly the defect it has. Needs
//! chromium (skipped with a message without it, unless `CI` is set).

#[path = "common/browser.rs"]
#[allow(dead_code)] // check_report is cli.rs's
mod browser;
use browser::{figure_check, FigureCheck};

/// A page of figures as `report.html` shows them (the same `figure svg` rule).
fn page(svgs: &[String]) -> String {
    let mut s = String::from(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>body{margin:0 auto;\
         padding:1rem;max-width:72rem}figure svg{max-width:100%;height:auto;display:block}\
         </style></head><body>",
    );
    for svg in svgs {
        s.push_str(&format!("<figure>{svg}<figcaption>f</figcaption></figure>"));
    }
    s.push_str("</body></html>");
    s
}

/// A 400 × 200 figure: a line plot with x tick labels `ticks` along its bottom, and `extra`.
fn figure(ticks: &[&str], extra: &str, px: f64) -> String {
    let mut s = String::from(
        "<svg width=\"400\" height=\"200\" viewBox=\"0 0 400 200\" xmlns=\"http://www.w3.org/2000/svg\">\
         <rect x=\"0\" y=\"0\" width=\"400\" height=\"200\" fill=\"#FFFFFF\"/>\
         <line x1=\"40\" y1=\"60\" x2=\"380\" y2=\"60\" stroke=\"#E1E1E1\"/>\
         <polyline fill=\"none\" stroke=\"#0072B2\" stroke-width=\"2\" points=\"40,160 150,120 260,90 380,70\"/>\
         <g class=\"legend\"><rect x=\"40\" y=\"4\" width=\"120\" height=\"22\" fill=\"#FFFFFF\"/>\
         <line x1=\"44\" y1=\"15\" x2=\"64\" y2=\"15\" stroke=\"#0072B2\" stroke-width=\"2\"/>\
         <text x=\"70\" y=\"15\" dy=\"0.35em\" font-size=\"14\">series</text></g>",
    );
    for (i, t) in ticks.iter().enumerate() {
        s.push_str(&format!(
            "<text x=\"{}\" y=\"175\" dy=\"0.76em\" text-anchor=\"middle\" font-size=\"{px}\">{t}</text>",
            60 + 70 * i
        ));
    }
    s.push_str(extra);
    s.push_str("</svg>");
    s
}

fn check(svgs: &[String]) -> Option<FigureCheck> {
    figure_check(&page(svgs))
}

#[test]
fn the_figure_check_fails_on_each_defect_and_passes_a_clean_figure() {
    let ticks = ["0", "500", "1000", "1500", "2000"];
    let clean = figure(&ticks, "", 14.0);
    let Some(ok) = check(std::slice::from_ref(&clean)) else {
        return;
    };
    assert_eq!(ok.figures, 1);
    assert!(ok.texts >= 6 && ok.marks >= 1, "{ok:?}");
    assert!(
        ok.problems.is_empty(),
        "a clean figure fails: {:?}",
        ok.problems
    );
    let broken = [
        (
            "overlapping texts",
            figure(
                &ticks,
                "<text x=\"200\" y=\"100\" font-size=\"14\">a label</text>\
                 <text x=\"210\" y=\"102\" font-size=\"14\">another label</text>",
                14.0,
            ),
        ),
        (
            "clipped text",
            figure(
                &ticks,
                "<text x=\"360\" y=\"100\" font-size=\"14\">1800.0 s</text>",
                14.0,
            ),
        ),
        (
            "legend covers a mark",
            figure(
                &ticks,
                "<g class=\"legend\"><rect x=\"200\" y=\"70\" width=\"90\" height=\"40\" fill=\"#FFFFFF\"/>\
                 <text x=\"210\" y=\"90\" font-size=\"14\">legend</text></g>",
                14.0,
            ),
        ),
        ("small text", figure(&ticks, "", 8.0)),
        (
            "repeated x tick label",
            figure(&["0", "0", "1", "2", "2"], "", 14.0),
        ),
    ];
    for (kind, svg) in &broken {
        let c = check(&[clean.clone(), svg.clone()]).expect("chromium");
        assert_eq!(c.figures, 2);
        assert!(c.count(kind) >= 1, "{kind}: not found in {:?}", c.problems);
        assert!(
            c.problems
                .iter()
                .all(|p| p.starts_with("figure 1: ") && p.contains(kind)),
            "{kind}: other problems too: {:?}",
            c.problems
        );
    }
    // a wide figure shrunk to the column: its 14 px text ends up under 10 px
    let wide = clean.replacen(
        "width=\"400\" height=\"200\" viewBox=\"0 0 400 200\"",
        "width=\"2400\" height=\"200\" viewBox=\"0 0 2400 200\"",
        1,
    );
    let c = check(&[wide]).expect("chromium");
    assert!(c.count("small text") >= 1, "{:?}", c.problems);
}
