//! The self-contained HTML reproduction report: `report.md` rendered by pulldown-cmark, every
//! SVG figure it links inlined (no external assets: one file to mail or open offline), a table of
//! contents from its headings, and a stylesheet that reads on a phone (tables scroll sideways,
//! figures shrink to the screen) and on a wide screen (a bounded text column).

use anyhow::{Context, Result};
use pulldown_cmark::{html, CowStr, Event, HeadingLevel, Options, Parser, Tag, TagEnd};
use std::path::Path;

/// Largest figure file inlined into report.html (the largest the report writes is ~0.5 MB): a
/// figure of the results directory swapped for something else is refused, never read forever.
const MAX_FIGURE_BYTES: u64 = 64 << 20;

const STYLE: &str = "\
:root{color-scheme:light dark}\
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;line-height:1.5;margin:0 auto;\
padding:1rem;max-width:72rem;color:#1b1b1b}\
h1{font-size:1.7rem}h2{font-size:1.35rem;border-bottom:1px solid #ddd;margin-top:2.2rem}\
h3{font-size:1.1rem}\
.table-wrap{overflow-x:auto;margin:1rem 0}\
table{border-collapse:collapse;font-size:.85rem;min-width:100%}\
th,td{border:1px solid #ccc;padding:.25rem .5rem;vertical-align:top}\
th{background:#f3f3f3}tr:nth-child(even) td{background:#fafafa}\
figure{margin:1rem 0}figure svg{max-width:100%;height:auto;display:block}\
figcaption{font-size:.85rem;color:#555}\
nav.toc{background:#f7f7f7;border:1px solid #e2e2e2;padding:.5rem 1rem;border-radius:4px}\
nav.toc ul{padding-left:1.2rem;margin:.2rem 0}\
code{background:#f3f3f3;padding:0 .2rem;border-radius:3px}\
@media (max-width:600px){body{padding:.5rem}table{font-size:.75rem}}\
figure svg{background:#fff}figcaption a{margin-left:.5rem;color:inherit}\
.fig-anchor{display:block;position:relative;top:-.5rem}\
figure:target{position:fixed;inset:0;margin:0;z-index:10;background:rgba(0,0,0,.85);overflow:auto;\
padding:1rem;box-sizing:border-box}\
figure:target svg{max-width:none;width:min(100%,2000px);margin:0 auto}\
figure:target figcaption{color:#eee;text-align:center}\
figure:target a.zoom,figure:not(:target) a.unzoom{display:none}\
@media (prefers-color-scheme:dark){body{background:#151515;color:#e4e4e4}\
h2{border-color:#444}th,td{border-color:#444}th{background:#262626}\
tr:nth-child(even) td{background:#1d1d1d}figcaption{color:#aaa}\
nav.toc{background:#1e1e1e;border-color:#3a3a3a}a{color:#8ab4f8}code{background:#262626}}\
@media print{:root{color-scheme:light}body{max-width:none;padding:0;color:#000;background:#fff}\
nav.toc,figcaption a{display:none}figure,table{break-inside:avoid}\
h2,h3{break-after:avoid}.table-wrap{overflow:visible}a{color:#000;text-decoration:none}}";

/// A heading's anchor: lower-case letters and digits, runs of anything else as one `-`;
/// numbered on repeats so every anchor is unique.
fn slug(text: &str, used: &mut Vec<String>) -> String {
    let mut s = String::new();
    for c in text.chars().flat_map(char::to_lowercase) {
        if c.is_alphanumeric() {
            s.push(c);
        } else if !s.ends_with('-') && !s.is_empty() {
            s.push('-');
        }
    }
    let base = s.trim_end_matches('-').to_string();
    let base = if base.is_empty() {
        "section".into()
    } else {
        base
    };
    let mut id = base.clone();
    let mut n = 1;
    while used.contains(&id) {
        n += 1;
        id = format!("{base}-{n}");
    }
    used.push(id.clone());
    id
}

/// A figure's anchor: `fig-` and its file name without `.svg` (file names are unique).
fn figure_id(file: &str) -> String {
    let stem = file.trim_end_matches(".svg");
    let mut id = String::from("fig-");
    for c in stem.chars() {
        id.push(if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
            c
        } else {
            '-'
        });
    }
    id
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Render `markdown` (whose figures are `![caption](file.svg)` links relative to `dir`) as one
/// self-contained HTML page titled `title`. A linked SVG that does not exist is an error naming it.
pub fn render(title: &str, markdown: &str, dir: &Path) -> Result<String> {
    let opts = Options::ENABLE_TABLES;
    // headings: (level, text, anchor) for the ids and the table of contents
    let mut used = Vec::new();
    let mut headings: Vec<(HeadingLevel, String, String)> = Vec::new();
    let mut current: Option<(HeadingLevel, String)> = None;
    for ev in Parser::new_ext(markdown, opts) {
        match ev {
            Event::Start(Tag::Heading { level, .. }) => current = Some((level, String::new())),
            Event::Text(t) | Event::Code(t) => {
                if let Some((_, s)) = current.as_mut() {
                    s.push_str(&t);
                }
            }
            Event::End(TagEnd::Heading(_)) => {
                if let Some((level, text)) = current.take() {
                    let id = slug(&text, &mut used);
                    headings.push((level, text, id));
                }
            }
            _ => {}
        }
    }
    let mut events = Vec::new();
    let mut heading_i = 0;
    let mut in_image: Option<(String, String)> = None;
    let mut figures: Vec<(String, String)> = Vec::new();
    for ev in Parser::new_ext(markdown, opts) {
        if let Some((_, caption)) = in_image.as_mut() {
            match ev {
                Event::End(TagEnd::Image) => {
                    let (file, caption) = in_image.take().unwrap_or_default();
                    let path = dir.join(&file);
                    let svg = crate::io::read_stored_text(&path, MAX_FIGURE_BYTES, "report figure")
                        .with_context(|| format!("report figure {}", path.display()))?
                        .with_context(|| format!("report figure {}: missing", path.display()))?;
                    let svg = svg.trim_start_matches(|c| c != '<');
                    let svg = match svg.strip_prefix("<?xml") {
                        Some(rest) => rest.split_once("?>").map_or(rest, |(_, r)| r),
                        None => svg,
                    };
                    // an anchor for the contents, the figure itself the enlarge target (CSS
                    // :target, no script): "enlarge" opens it over the page, "close" goes back
                    let id = figure_id(&file);
                    events.push(Event::Html(CowStr::from(format!(
                        "<span class=\"fig-anchor\" id=\"{id}\"></span><figure id=\"{id}-view\">{svg}\
                         <figcaption>{}<a class=\"zoom\" href=\"#{id}-view\">enlarge</a>\
                         <a class=\"unzoom\" href=\"#{id}\">close</a></figcaption></figure>",
                        escape(&caption)
                    ))));
                    figures.push((id, caption));
                }
                Event::Text(t) | Event::Code(t) | Event::InlineHtml(t) => caption.push_str(&t),
                _ => {}
            }
            continue;
        }
        match ev {
            Event::Start(Tag::Image { dest_url, .. }) if dest_url.ends_with(".svg") => {
                in_image = Some((dest_url.to_string(), String::new()));
            }
            Event::Start(Tag::Heading {
                level,
                classes,
                attrs,
                ..
            }) => {
                let id = headings.get(heading_i).map(|h| CowStr::from(h.2.clone()));
                heading_i += 1;
                events.push(Event::Start(Tag::Heading {
                    level,
                    id,
                    classes,
                    attrs,
                }));
            }
            Event::Start(Tag::Table(a)) => {
                events.push(Event::Html("<div class=\"table-wrap\">".into()));
                events.push(Event::Start(Tag::Table(a)));
            }
            Event::End(TagEnd::Table) => {
                events.push(Event::End(TagEnd::Table));
                events.push(Event::Html("</div>".into()));
            }
            e => events.push(e),
        }
    }
    let mut body = String::new();
    html::push_html(&mut body, events.into_iter());
    let mut toc = String::from("<nav class=\"toc\"><strong>Contents</strong><ul>");
    let mut open_sub = false;
    for (level, text, id) in &headings {
        match level {
            HeadingLevel::H2 => {
                if open_sub {
                    toc.push_str("</ul></li>");
                }
                toc.push_str(&format!("<li><a href=\"#{id}\">{}</a>", escape(text)));
                toc.push_str("<ul>");
                open_sub = true;
            }
            HeadingLevel::H3 if open_sub => {
                toc.push_str(&format!("<li><a href=\"#{id}\">{}</a></li>", escape(text)));
            }
            _ => {}
        }
    }
    if open_sub {
        toc.push_str("</ul></li>");
    }
    if !figures.is_empty() {
        toc.push_str("<li>Figures<ul>");
        for (id, caption) in &figures {
            toc.push_str(&format!(
                "<li><a href=\"#{id}\">{}</a></li>",
                escape(caption)
            ));
        }
        toc.push_str("</ul></li>");
    }
    toc.push_str("</ul></nav>");
    // the table of contents goes after the first heading (the page title)
    let split = body.find("</h1>").map_or(0, |i| i + "</h1>".len());
    let (head, rest) = body.split_at(split);
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{}</title><style>{STYLE}</style></head><body>\n{head}\n{toc}\n{rest}</body></html>\n",
        escape(title)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inlines_figures_anchors_headings_and_wraps_tables() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("f.svg"),
            "<?xml version=\"1.0\"?><svg viewBox=\"0 0 1 1\"><rect/></svg>",
        )
        .unwrap();
        let md = "# Report\n\n## Tables & figures\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n\
                  ![Fig. 1: a <test>](f.svg)\n\n### Sub\n\n## Tables & figures\n";
        let html = render("t", md, dir.path()).unwrap();
        assert!(html.contains("<svg viewBox=\"0 0 1 1\"><rect/></svg>"));
        assert!(!html.contains("<?xml") && !html.contains("<img"));
        assert!(html.contains("<figcaption>Fig. 1: a &lt;test&gt;<a class=\"zoom\""));
        assert!(html.contains("id=\"fig-f\"") && html.contains("<figure id=\"fig-f-view\">"));
        assert!(html.contains("<a href=\"#fig-f\">Fig. 1: a &lt;test&gt;</a>"));
        assert!(html.contains("prefers-color-scheme:dark") && html.contains("@media print"));
        assert!(html.contains("id=\"tables-figures\"") && html.contains("id=\"tables-figures-2\""));
        assert!(html.contains("<a href=\"#sub\">Sub</a>"));
        assert!(html.contains("<div class=\"table-wrap\"><table>"));
        assert!(html.contains("name=\"viewport\""));
        assert!(html.find("<nav").unwrap() > html.find("</h1>").unwrap());
        let err = render("t", "![x](missing.svg)", dir.path()).unwrap_err();
        assert!(format!("{err:#}").contains("missing.svg"));
    }
}
