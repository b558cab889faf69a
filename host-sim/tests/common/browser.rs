//! The browser check of `report.html` (issue 13, item 7): Debian's `chromium`, headless, renders
//! the report; the DOM it parsed must hold every figure `report.md` links as an inline `<svg>` with
//! a size and content, every table-of-contents link must resolve, and nothing external may be
//! referenced. The page in an iframe of a phone's width and of a wide screen's, with a measuring
//! script beside it (the report itself has none), gives the laid-out geometry at both widths, and
//! a screenshot at each (kept as artifacts: `browser/` under the reproduce output, with the
//! dumped DOM and the harness pages) must not be blank and must show every figure painted.
//!
//! Chromium is found as `$HESS_CHROMIUM`, else `chromium`, `chromium-browser` or `google-chrome`
//! on the PATH. Without one the check fails when `CI` is set (`.ci/run` installs it) and is
//! skipped with a message otherwise.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Phone and wide viewport widths [CSS px] (an iPhone 12-15 and a wide desktop window).
pub const PHONE_WIDTH: u32 = 390;
pub const WIDE_WIDTH: u32 = 1600;
/// A phone screen's height: the frame of the layout probe, and the shortest screenshot [px].
const PHONE_HEIGHT: u32 = 844;
/// The screenshots are as tall as the page up to this height [px] (chromium's limit for one
/// capture is about 16 k; the figures below it are checked by the layout probe only).
const TALL_CAP: u32 = 16_000;

/// The chromium binary, or why there is none.
fn chromium() -> Result<PathBuf, String> {
    if let Ok(p) = std::env::var("HESS_CHROMIUM") {
        return Ok(PathBuf::from(p));
    }
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        let ok = Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Ok(PathBuf::from(name));
        }
    }
    Err("no chromium on the PATH (Debian: apt-get install chromium; or set HESS_CHROMIUM)".into())
}

/// Run headless chromium on `url` with `extra` arguments; its standard output.
fn run(chrome: &Path, profile: &Path, extra: &[String], url: &str) -> String {
    let mut cmd = Command::new(chrome);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--no-first-run",
        "--disable-extensions",
        "--force-device-scale-factor=1",
        // a fresh profile per call: no state shared with another run or another user
        &format!("--user-data-dir={}", profile.display()),
    ]);
    cmd.args(extra).arg(url);
    let o = cmd.output().expect("run chromium");
    assert!(
        o.status.success(),
        "chromium {extra:?} {url} failed ({}): {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The value of attribute `name` in the start tag `tag` (`<svg … name="v" …>`).
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let mut rest = tag;
    while let Some(i) = rest.find(name) {
        let before = rest[..i].chars().last();
        let after = &rest[i + name.len()..];
        if before.is_some_and(char::is_whitespace) && after.starts_with("=\"") {
            return after[2..].split('"').next();
        }
        rest = &rest[i + name.len()..];
    }
    None
}

/// Every value of attribute `name` anywhere in `html`.
fn attr_values<'a>(html: &'a str, name: &str) -> Vec<&'a str> {
    let pat = format!(" {name}=\"");
    html.match_indices(&pat)
        .filter_map(|(i, _)| html[i + pat.len()..].split('"').next())
        .collect()
}

/// The figure files `report.md` links, in order (`![caption (f.svg)](f.svg)`).
fn linked_figures(md: &str) -> Vec<String> {
    md.match_indices("](")
        .filter_map(|(i, _)| md[i + 2..].split(')').next())
        .filter(|f| f.ends_with(".svg"))
        .map(str::to_string)
        .collect()
}

/// Check the DOM chromium parsed: every linked figure inline with size and content, every
/// in-page link resolving, no external reference. Returns the figure count.
fn check_dom(dom: &str, figures: &[String]) -> usize {
    assert!(dom.contains("<nav class=\"toc\""), "no table of contents");
    let blocks: Vec<&str> = dom
        .split("<figure")
        .skip(1)
        .map(|b| b.split("</figure>").next().unwrap_or(""))
        .collect();
    assert_eq!(
        blocks.len(),
        figures.len(),
        "report.html has {} <figure>s, report.md links {} figures",
        blocks.len(),
        figures.len()
    );
    for (block, file) in blocks.iter().zip(figures) {
        let caption = block
            .split("<figcaption>")
            .nth(1)
            .and_then(|c| c.split("</figcaption>").next())
            .unwrap_or_else(|| panic!("{file}: figure without a caption"));
        assert!(
            caption.contains(&format!("({file})")),
            "figure order: expected {file}, caption is {caption:?}"
        );
        let start = block
            .find("<svg")
            .unwrap_or_else(|| panic!("{file}: no inline <svg>"));
        let tag = &block[start..start + block[start..].find('>').expect("svg start tag")];
        for a in ["width", "height"] {
            let v: f64 = attr(tag, a)
                .unwrap_or_else(|| panic!("{file}: <svg> without {a}: {tag}"))
                .trim_end_matches("px")
                .parse()
                .unwrap_or_else(|e| panic!("{file}: <svg {a}>: {e}"));
            assert!(v > 0.0, "{file}: <svg {a}=\"{v}\">");
        }
        let vb: Vec<f64> = attr(tag, "viewBox")
            .unwrap_or_else(|| panic!("{file}: <svg> without viewBox: {tag}"))
            .split([' ', ','])
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().expect("viewBox number"))
            .collect();
        assert!(
            vb.len() == 4 && vb[2] > 0.0 && vb[3] > 0.0,
            "{file}: viewBox {vb:?}"
        );
        let body = &block[start..];
        let shapes = [
            "<path",
            "<line",
            "<polyline",
            "<polygon",
            "<rect",
            "<circle",
        ]
        .iter()
        .map(|s| body.matches(s).count())
        .sum::<usize>();
        let texts = body.matches("<text").count();
        assert!(
            shapes >= 5 && texts >= 2,
            "{file}: an almost empty figure ({shapes} shapes, {texts} texts)"
        );
        assert!(body.contains("</svg>"), "{file}: <svg> not closed");
    }
    // every in-page link resolves; the table of contents has one per H2 at least
    let ids = attr_values(dom, "id");
    let hrefs = attr_values(dom, "href");
    let toc = dom
        .split("<nav class=\"toc\"")
        .nth(1)
        .and_then(|t| t.split("</nav>").next())
        .unwrap_or("");
    let toc_links = attr_values(toc, "href");
    assert!(
        toc_links.len() >= dom.matches("<h2").count() && !toc_links.is_empty(),
        "the table of contents has {} links for {} sections",
        toc_links.len(),
        dom.matches("<h2").count()
    );
    for h in &hrefs {
        let id = h.strip_prefix('#').unwrap_or_else(|| {
            panic!("external reference href=\"{h}\" (the report must be self-contained)")
        });
        assert!(ids.contains(&id), "link #{id} resolves to no id");
    }
    // nothing fetched: no src attribute, no stylesheet link, no url() other than a fragment
    for pat in [" src=\"", "<link", "<img", "<script", "<iframe", "@import"] {
        assert!(!dom.contains(pat), "report.html references `{pat}`");
    }
    for (i, _) in dom.match_indices("url(") {
        let arg = dom[i + 4..].trim_start_matches(['"', '\'']);
        assert!(
            arg.starts_with('#'),
            "external url({})",
            &arg[..arg.len().min(40)]
        );
    }
    blocks.len()
}

/// One figure's box as the browser laid it out [CSS px, page coordinates].
#[derive(Debug, Clone, Copy)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

/// The laid-out page at one viewport width: its size and every figure's `<svg>` box.
#[derive(Debug)]
struct Layout {
    inner_width: f64,
    scroll_width: f64,
    scroll_height: f64,
    figures: Vec<Rect>,
}

/// A page that shows `report` (its HTML source) in an iframe `width` × `height` px: headless
/// chromium's window is at least 500 px wide, while an iframe is a viewport of its own (media
/// queries included), so a phone width is an iframe. `probe` adds the measuring script, which
/// runs once the frame has loaded and writes the numbers into the page, which `--dump-dom` then
/// prints (its markers are split in the source so that only the written text carries them).
fn harness(report: &str, width: u32, height: u32, probe: bool) -> String {
    const PROBE: &str = "<script>window.addEventListener('load',function(){\
var f=document.getElementById('f'),w=f.contentWindow,d=f.contentDocument,r=[];\
d.querySelectorAll('figure svg').forEach(function(s){var b=s.getBoundingClientRect();\
r.push([b.left+w.scrollX,b.top+w.scrollY,b.width,b.height].join(','));});\
var e=d.documentElement,p=document.createElement('pre');\
p.textContent='LAY'+'OUT '+w.innerWidth+' '+e.scrollWidth+' '+e.scrollHeight+'|'+r.join(';')+'|E'+'ND';\
document.body.appendChild(p);});</script>";
    let doc = report.replace('&', "&amp;").replace('"', "&quot;");
    format!(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>html,body{{margin:0;\
         padding:0;background:#fff}}iframe{{border:0;display:block}}</style></head><body>\
         <iframe id=\"f\" scrolling=\"no\" width=\"{width}\" height=\"{height}\" \
         srcdoc=\"{doc}\"></iframe>{}</body></html>",
        if probe { PROBE } else { "" }
    )
}

/// Removes its file when dropped (the harness pages are copies of the report, 7 MB each: kept
/// only when a check fails on them, for a look).
struct Remove(PathBuf);

impl Drop for Remove {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

/// Headless chromium's narrowest window [px].
const MIN_WINDOW: u32 = 500;

/// The layout at `width` (the probe in a frame one phone screen tall).
fn layout(chrome: &Path, profile: &Path, art: &Path, report: &str, width: u32) -> Layout {
    let page = art.join(format!("layout-probe-{width}.html"));
    std::fs::write(&page, harness(report, width, PHONE_HEIGHT, true)).unwrap();
    let _remove_page = Remove(page.clone());
    let dom = run(
        chrome,
        profile,
        &[
            format!("--window-size={},{PHONE_HEIGHT}", width.max(MIN_WINDOW)),
            "--virtual-time-budget=20000".into(),
            "--dump-dom".into(),
        ],
        &format!("file://{}", page.display()),
    );
    let line = dom
        .split("LAYOUT ")
        .nth(1)
        .and_then(|s| s.split("|END").next())
        .expect("the layout probe did not run");
    let (head, figs) = line.split_once('|').expect("probe output");
    let n: Vec<f64> = head
        .split(' ')
        .map(|s| s.parse().unwrap_or_else(|e| panic!("probe {head:?}: {e}")))
        .collect();
    let figures = figs
        .split(';')
        .filter(|s| !s.is_empty())
        .map(|f| {
            let v: Vec<f64> = f.split(',').map(|s| s.parse().expect("rect")).collect();
            Rect {
                x: v[0],
                y: v[1],
                w: v[2],
                h: v[3],
            }
        })
        .collect();
    Layout {
        inner_width: n[0],
        scroll_width: n[1],
        scroll_height: n[2],
        figures,
    }
}

/// The laid-out figures: each has an area, fits the viewport's width, and they follow one
/// another down the page without overlapping; the page itself does not scroll sideways.
fn check_layout(l: &Layout, count: usize, width: u32) {
    assert_eq!(l.figures.len(), count, "{width} px: figures laid out");
    assert!(
        (l.inner_width - f64::from(width)).abs() < 1.0,
        "viewport {} px, asked for {width}",
        l.inner_width
    );
    assert!(
        l.scroll_width <= l.inner_width + 1.0,
        "{width} px: the page scrolls sideways ({} px wide)",
        l.scroll_width
    );
    let mut bottom = 0.0;
    for (i, r) in l.figures.iter().enumerate() {
        // a figure spans most of the text column (the column is at most 72rem, the svg at most
        // 1100 px), and is not squashed flat
        assert!(
            r.w >= 0.5 * f64::from(width.min(1100)) && r.h >= 0.2 * r.w,
            "{width} px: figure {i} collapsed to {r:?}"
        );
        assert!(
            r.x >= 0.0 && r.x + r.w <= l.inner_width + 1.0,
            "{width} px: figure {i} overflows the viewport: {r:?}"
        );
        assert!(
            r.y >= bottom - 0.5,
            "{width} px: figure {i} overlaps the one before: {r:?}"
        );
        bottom = r.y + r.h;
    }
    assert!(
        bottom <= l.scroll_height + 1.0,
        "{width} px: figures below the page"
    );
}

/// A decoded RGB(A) screenshot.
struct Shot {
    width: usize,
    height: usize,
    /// bytes per pixel
    bpp: usize,
    data: Vec<u8>,
}

impl Shot {
    fn load(path: &Path) -> Shot {
        let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut dec = png::Decoder::new(std::io::BufReader::new(file));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = dec.read_info().expect("png header");
        let mut data = vec![0; reader.output_buffer_size().expect("png size")];
        let info = reader.next_frame(&mut data).expect("png frame");
        data.truncate(info.buffer_size());
        Shot {
            width: info.width as usize,
            height: info.height as usize,
            bpp: info.color_type.samples(),
            data,
        }
    }

    /// Pixel (x, y) is not (near) white.
    fn ink(&self, x: usize, y: usize) -> bool {
        let i = (y * self.width + x) * self.bpp;
        self.data[i..i + 3.min(self.bpp)].iter().any(|&c| c < 235)
    }

    /// Fraction of non-white pixels in the box `x0..x1` × `y0..y1` (clipped to the image).
    fn ink_fraction(&self, (x0, x1): (usize, usize), (y0, y1): (usize, usize)) -> f64 {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        let n = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter(|&(x, y)| self.ink(x, y))
            .count();
        n as f64 / ((y1.saturating_sub(y0)).max(1) * (x1.saturating_sub(x0)).max(1)) as f64
    }

    fn distinct_colours(&self) -> usize {
        let mut seen = std::collections::HashSet::new();
        for px in self.data.chunks(self.bpp) {
            seen.insert(px.to_vec());
        }
        seen.len()
    }
}

/// A screenshot of the report at viewport `width`, `height` px tall (the harness frame), into
/// `png`; it must not be blank, and every figure of `l` inside it must be painted (ink in its
/// box, not an empty rectangle). Returns how many figures it checked.
#[allow(clippy::too_many_arguments)]
fn screenshot(
    chrome: &Path,
    profile: &Path,
    art: &Path,
    report: &str,
    png: &Path,
    width: u32,
    height: u32,
    l: &Layout,
    figures: &[String],
) -> usize {
    let page = art.join(format!("screenshot-{width}.html"));
    std::fs::write(&page, harness(report, width, height, false)).unwrap();
    let _remove_page = Remove(page.clone());
    let _ = std::fs::remove_file(png);
    run(
        chrome,
        profile,
        &[
            format!("--window-size={},{height}", width.max(MIN_WINDOW)),
            "--virtual-time-budget=20000".into(),
            format!("--screenshot={}", png.display()),
        ],
        &format!("file://{}", page.display()),
    );
    let s = Shot::load(png);
    assert_eq!(
        (s.width, s.height),
        (width.max(MIN_WINDOW) as usize, height as usize),
        "{}",
        png.display()
    );
    let frame = (0, width as usize);
    let ink = s.ink_fraction(frame, (0, s.height));
    assert!(
        ink > 0.02 && s.distinct_colours() > 16,
        "{}: blank screenshot ({:.2} % ink, {} colours)",
        png.display(),
        100.0 * ink,
        s.distinct_colours()
    );
    let mut painted = 0;
    for (i, r) in l.figures.iter().enumerate() {
        let (y0, y1) = (r.y as usize, (r.y + r.h) as usize);
        if y1 > s.height {
            break;
        }
        let ink = s.ink_fraction((r.x as usize, (r.x + r.w) as usize), (y0, y1));
        assert!(
            ink > 0.01,
            "{}: figure {i} ({}) is not painted ({:.3} % ink in its box)",
            png.display(),
            figures[i],
            100.0 * ink
        );
        painted += 1;
    }
    assert!(painted >= 1, "{}: no figure inside", png.display());
    painted
}

/// The figure check (issue 21, item 2), run in the page laid out at [`WIDE_WIDTH`]: for every
/// `figure svg`, from the boxes chromium laid out, (1) no two text boxes overlap (by more than
/// 2 px each way: the boxes include the line gap), (2) no text box reaches outside its SVG's
/// viewport, (3) no legend box (a `g.legend`, or plotters' own translucent white legend box)
/// covers a plotted mark (a shape that is not grid, not a white background and not part of the
/// legend: lines and paths sampled every 2 px, filled shapes by their box), (4) every text is at
/// least 10 px as shown, and (5) adjacent tick labels along one axis differ (numeric labels on one
/// row, centred, or in one column, right-aligned; two equal neighbours count where they are as
/// far apart as a neighbouring pair, i.e. on one evenly spaced axis, not the last tick of one
/// panel and the first of the panel under it). Writes one line per figure:
/// `index|texts|marks|problem<TAB>problem…`.
const FIGCHECK: &str = r#"<script>window.addEventListener('load',function(){
var f=document.getElementById('f'),d=f.contentDocument,w=f.contentWindow,out=[];
function bx(b){return [b.left,b.top,b.right,b.bottom];}
function inter(a,b,t){return Math.min(a[2],b[2])-Math.max(a[0],b[0])>t&&Math.min(a[3],b[3])-Math.max(a[1],b[1])>t;}
function rgb(c){if(!c||c==='none')return null;var m=c.match(/^#([0-9a-f]{6})$/i);
 if(m){var n=parseInt(m[1],16);return [n>>16,(n>>8)&255,n&255];}
 m=c.match(/rgba?\((\d+),\s*(\d+),\s*(\d+)/);return m?[+m[1],+m[2],+m[3]]:null;}
function light(c){return c&&c[0]>200&&c[1]>200&&c[2]>200;}
function num(t){return /^[-−]?[0-9][0-9.,]*%?$/.test(t);}
d.querySelectorAll('figure svg').forEach(function(s,fi){
 var sb=s.getBoundingClientRect(),vb=s.viewBox&&s.viewBox.baseVal,
  k=vb&&vb.width?sb.width/vb.width:1,P=[],T=[];
 s.querySelectorAll('text').forEach(function(t){var x=t.textContent.trim();if(!x)return;
  T.push({t:x,b:bx(t.getBoundingClientRect()),px:parseFloat(w.getComputedStyle(t).fontSize)*k,
   a:t.getAttribute('text-anchor')||'start',y:t.getAttribute('y'),x:t.getAttribute('x')});});
 T.forEach(function(a,i){
  if(a.px<10-1e-6)P.push('small text ('+a.px.toFixed(1)+' px): '+a.t);
  if(a.b[0]<sb.left-0.5||a.b[1]<sb.top-0.5||a.b[2]>sb.right+0.5||a.b[3]>sb.bottom+0.5)P.push('clipped text: '+a.t);
  for(var j=i+1;j<T.length;j++)if(inter(a.b,T[j].b,2))P.push('overlapping texts: '+a.t+' / '+T[j].t);});
 var L=[];
 s.querySelectorAll('g.legend').forEach(function(g){L.push(bx(g.getBoundingClientRect()));});
 s.querySelectorAll('rect').forEach(function(r){var o=parseFloat(r.getAttribute('opacity'));
  if(o>0&&o<1&&light(rgb(r.getAttribute('fill')))&&!r.closest('g.legend'))L.push(bx(r.getBoundingClientRect()));});
 var marks=0;
 s.querySelectorAll('path,polyline,polygon,line,circle,rect,ellipse').forEach(function(e){
  if(e.closest('g.legend'))return;
  var st=rgb(e.getAttribute('stroke')),fl=rgb(e.getAttribute('fill')),op=parseFloat(e.getAttribute('opacity')||'1');
  var tag=e.tagName.toLowerCase();
  if(tag==='rect'&&(light(fl)||op<1))return;
  if((tag==='line'||tag==='polyline'||tag==='path')&&!fl&&(light(st)||op<=0.2))return;
  if(!st&&!fl&&tag!=='path')return;
  marks++;var eb=bx(e.getBoundingClientRect());
  L.forEach(function(lb){if(!inter(lb,eb,0))return;var hit=false;
   if((tag==='line'||tag==='polyline'||tag==='path')&&e.getTotalLength){var len=e.getTotalLength(),n=Math.min(4000,Math.ceil(len/2)+1);
    for(var q=0;q<=n&&!hit;q++){var p=e.getPointAtLength(len*q/n),x=sb.left+p.x*k,y=sb.top+p.y*k;
     hit=x>lb[0]+1&&x<lb[2]-1&&y>lb[1]+1&&y<lb[3]-1;}}
   else hit=inter(lb,eb,1);
   if(hit)P.push('legend covers a mark: '+tag);});});
 function dup(list,key,sortk,name){var g={};list.forEach(function(a){var kk=key(a);if(kk===null)return;(g[kk]=g[kk]||[]).push(a);});
  Object.keys(g).forEach(function(kk){var r=g[kk].slice().sort(function(a,b){return sortk(a)-sortk(b);});
   var c=function(a){return (a.b[0]+a.b[2])/2*(name==='x')+(a.b[1]+a.b[3])/2*(name==='y');};
   var gap=function(i){return i>0&&i<r.length?c(r[i])-c(r[i-1]):NaN;};
   var even=function(g,h){return Math.abs(g-h)<=0.1*Math.max(g,h);};
   for(var i=1;i<r.length;i++)if(r[i].t===r[i-1].t&&(even(gap(i),gap(i-1))||even(gap(i),gap(i+1))))
    P.push('repeated '+name+' tick label: '+r[i].t);});}
 var N=T.filter(function(a){return num(a.t);});
 dup(N,function(a){return a.a==='middle'?a.y+'@'+a.px.toFixed(2):null;},function(a){return a.b[0];},'x');
 dup(N,function(a){return a.a==='end'?a.x+'@'+a.px.toFixed(2):null;},function(a){return a.b[1];},'y');
 out.push(fi+'|'+T.length+'|'+marks+'|'+P.join('\t'));});
var p=document.createElement('pre');p.textContent='FIG'+'CHECK\n'+out.join('\n')+'\nE'+'ND';document.body.appendChild(p);});</script>"#;

/// What the figure check found: figures and text boxes checked, marks seen, and every problem
/// (`figure i: what`).
#[derive(Debug, Default)]
pub struct FigureCheck {
    pub figures: usize,
    pub texts: usize,
    pub marks: usize,
    pub problems: Vec<String>,
}

impl FigureCheck {
    /// Problems of one kind (the text before the first `:` of a problem's description).
    #[allow(dead_code)] // used by figure_check.rs, not by cli.rs
    pub fn count(&self, kind: &str) -> usize {
        self.problems.iter().filter(|p| p.contains(kind)).count()
    }
}

/// Run the figure check on `report` (an HTML page's source) in a frame [`WIDE_WIDTH`] wide.
pub fn figure_check_in(chrome: &Path, profile: &Path, art: &Path, report: &str) -> FigureCheck {
    let doc = report.replace('&', "&amp;").replace('"', "&quot;");
    let page = art.join("figure-check.html");
    std::fs::write(
        &page,
        format!(
            "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>html,body{{margin:0;\
             padding:0}}iframe{{border:0;display:block}}</style></head><body><iframe id=\"f\" \
             scrolling=\"no\" width=\"{WIDE_WIDTH}\" height=\"{PHONE_HEIGHT}\" srcdoc=\"{doc}\">\
             </iframe>{FIGCHECK}</body></html>"
        ),
    )
    .unwrap();
    let _remove_page = Remove(page.clone());
    let dom = run(
        chrome,
        profile,
        &[
            format!("--window-size={WIDE_WIDTH},{PHONE_HEIGHT}"),
            "--virtual-time-budget=30000".into(),
            "--dump-dom".into(),
        ],
        &format!("file://{}", page.display()),
    );
    let body = dom
        .split("FIGCHECK\n")
        .nth(1)
        .and_then(|s| s.split("\nEND").next())
        .expect("the figure check did not run");
    let mut c = FigureCheck::default();
    for line in body.lines().filter(|l| !l.is_empty()) {
        let mut f = line.splitn(4, '|');
        let (i, texts, marks, problems) = (
            f.next().unwrap_or(""),
            f.next().unwrap_or("0"),
            f.next().unwrap_or("0"),
            f.next().unwrap_or(""),
        );
        c.figures += 1;
        c.texts += texts.parse::<usize>().expect("text count");
        c.marks += marks.parse::<usize>().expect("mark count");
        for p in problems.split('\t').filter(|p| !p.is_empty()) {
            // the dumped DOM escapes the page's text
            let p = p
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&");
            c.problems.push(format!("figure {i}: {p}"));
        }
    }
    c
}

/// [`figure_check_in`] on `html` with chromium found as for [`check_report`]; None (after
/// saying why) where there is none and `CI` is not set.
#[allow(dead_code)] // used by figure_check.rs, not by cli.rs
pub fn figure_check(html: &str) -> Option<FigureCheck> {
    let chrome = match chromium() {
        Ok(c) => c,
        Err(why) if std::env::var_os("CI").is_some() => {
            panic!("the figure check cannot run in CI: {why}")
        }
        Err(why) => {
            eprintln!("SKIPPED the figure check: {why}");
            return None;
        }
    };
    let art = tempfile::tempdir().unwrap();
    let profile = tempfile::tempdir().unwrap();
    Some(figure_check_in(&chrome, profile.path(), art.path(), html))
}

/// The whole check of `dir/report.html` (written by `hess reproduce` into `dir`); screenshots,
/// the dumped DOM and the harness pages go to `dir/browser/`. Returns false (after saying why)
/// if it was skipped.
pub fn check_report(dir: &Path) -> bool {
    let chrome = match chromium() {
        Ok(c) => c,
        Err(why) if std::env::var_os("CI").is_some() => {
            panic!("the browser test cannot run in CI: {why} (.ci/run installs it)")
        }
        Err(why) => {
            eprintln!("SKIPPED the browser check of report.html: {why}");
            return false;
        }
    };
    let dir = std::fs::canonicalize(dir).expect("reproduce output");
    let html = dir.join("report.html");
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    let figures = linked_figures(&md);
    assert!(!figures.is_empty(), "report.md links no figure");
    let art = dir.join("browser");
    std::fs::create_dir_all(&art).unwrap();
    let profile = tempfile::tempdir().unwrap();
    // 1. the DOM chromium parsed
    let dom = run(
        &chrome,
        profile.path(),
        &["--dump-dom".into()],
        &format!("file://{}", html.display()),
    );
    std::fs::write(art.join("report.dom.html"), &dom).unwrap();
    let count = check_dom(&dom, &figures);
    // 2. the geometry at a phone width and a wide width, then a screenshot of each, as tall as
    // the page (up to what one capture holds)
    let source = std::fs::read_to_string(&html).unwrap();
    let mut summary = Vec::new();
    for width in [PHONE_WIDTH, WIDE_WIDTH] {
        let l = layout(&chrome, profile.path(), &art, &source, width);
        check_layout(&l, count, width);
        let tall = (l.scroll_height.ceil() as u32).clamp(PHONE_HEIGHT, TALL_CAP);
        let png = art.join(format!("report-{width}.png"));
        let painted = screenshot(
            &chrome,
            profile.path(),
            &art,
            &source,
            &png,
            width,
            tall,
            &l,
            &figures,
        );
        summary.push(format!(
            "{width} px: page {:.0} px tall, {painted} figures checked in {}",
            l.scroll_height,
            png.display()
        ));
    }
    eprintln!(
        "browser check: {count} figures inline and laid out; {}",
        summary.join("; ")
    );
    // 3. the figures' text, legends and ticks as laid out at the wide width (issue 21)
    let fc = figure_check_in(&chrome, profile.path(), &art, &source);
    eprintln!(
        "figure check at {WIDE_WIDTH} px: {} figures, {} text boxes, {} marks checked, {} problems",
        fc.figures,
        fc.texts,
        fc.marks,
        fc.problems.len()
    );
    assert_eq!(fc.figures, count, "figure check: figures seen");
    assert!(
        fc.problems.is_empty(),
        "figure check: {} problems, first ones:\n{}",
        fc.problems.len(),
        fc.problems
            .iter()
            .take(40)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    true
}
