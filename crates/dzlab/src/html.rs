//! # `report.html`: one self-contained page per command
//!
//! `dzlab run`, `compare`, `sweep`, `montecarlo` and every `reproduce` write `report.html` beside
//! their other files: the scenario or study summary, the metrics tables, the claims (paper / ours /
//! criterion / verdict, coloured by verdict), the sensitivity and other tables of `report.json`,
//! the SVG plots the command drew (inlined), and for arms an animation of successive poses
//! (forward kinematics in Rust, [`poses`]; a small inline script moves the stick figure).
//!
//! The page needs nothing outside itself: no network, no CDN, no external script or style; every
//! text is escaped ([`esc`]). It is built from the data the command already has (`report.json`'s
//! content, the metrics, the SVG files it wrote) and is not part of any result: `report.json`
//! and the other files are unchanged by it, and the frozen-hash test does not read it.
//!
//! For checks in a browser, the page records script errors in the `data-errors` attribute of
//! `<html>` (absent when there are none) and sets `data-ready="1"` once its script has run.

pub mod poses;

use crate::numfmt;
use anyhow::{Context, Result};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

pub use poses::Poses;

/// The file name every command writes.
pub const FILE: &str = "report.html";

/// Marks the start of a command's writes into `dir` (created if missing): a placeholder
/// `report.html` saying that the command has not finished (it stays if the command stops before
/// its end), whose modification time, from the file system's own clock, is returned. The plots
/// the finished page inlines are the SVG files modified at or after it ([`Page::plots`]), so a
/// reused folder's older plots are left out.
pub fn start(dir: &Path) -> Result<SystemTime> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(FILE);
    let page = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>dzlab: not finished</title></head>\n<body><p>This dzlab command has not finished (or was stopped): the report is written when it completes.</p></body></html>\n";
    crate::stream::write_atomic(&path, page)?;
    std::fs::metadata(&path).and_then(|m| m.modified()).with_context(|| format!("cannot read {}", path.display()))
}

/// Escapes text for HTML element content and quoted attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The page's style. Layout: nothing may be wider than the window (1 400 px in the CI check,
/// `.ci/check_html.py`): table cells and preformatted text wrap, anywhere if they must (a table's
/// columns keep their full width while it fits; a long identifier breaks only when it does not;
/// numbers never break, and a table of many columns is split, [`Page::table`]), plots scale down
/// to their box.
const STYLE: &str = r#"
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1280px;padding:0 16px 48px;color:#1d1d1f;line-height:1.4}
h1{font-size:1.6em;margin:18px 0 4px}h2{font-size:1.25em;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}h3{font-size:1.05em;margin:16px 0 6px}
.sub{color:#555;margin:0 0 12px}
nav a{margin-right:12px}
table{border-collapse:collapse;margin:6px 0 12px;font-size:13px}
th,td{border:1px solid #d0d0d0;padding:3px 7px;vertical-align:top;text-align:left;overflow-wrap:anywhere}
th{background:#f2f2f4;position:sticky;top:0}
td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
caption{text-align:left;font-size:12px;color:#555;padding:2px 0}
table.sweep th,table.sweep td{overflow-wrap:break-word}
table.kv th{position:static;text-align:left}
tr.holds td{background:#e7f5ea}tr.fails td{background:#fdeaea}tr.best td{background:#e7f5ea;font-weight:600}
td.verdict{font-weight:600;white-space:nowrap}tr.holds td.verdict{color:#116329}tr.fails td.verdict{color:#a40e26}
table table{margin:0;font-size:12px}
.muted{color:#888}
.scroll{overflow-x:auto}
details{margin:6px 0}summary{cursor:pointer;font-weight:600}
table.failed code{font-size:12px;overflow-wrap:anywhere;word-break:break-all}
pre{background:#f6f6f8;padding:8px;font-size:12px;white-space:pre-wrap;overflow-wrap:anywhere}
.plots{display:flex;flex-wrap:wrap;gap:8px}
figure{margin:0;border:1px solid #e2e2e2;background:#fff}
figure.plot{flex:1 1 560px;max-width:720px}
figure svg{display:block;max-width:100%;height:auto;user-select:none}
p.zoom-hint{font-size:12px;color:#555;margin:2px 0}
figcaption{font-size:12px;color:#555;padding:2px 6px}
figure.poses{padding:6px}
.controls{display:flex;gap:10px;align-items:center;font-size:13px;padding:4px 0}
.controls input[type=range]{flex:1}
"#;

/// Records script errors (uncaught errors, rejections, `console.error`) in `<html data-errors>`;
/// runs first, so it sees the errors of everything after it.
const ERROR_HOOK: &str = r#"(function(){var e=[];function rec(m){e.push(String(m));document.documentElement.setAttribute('data-errors',e.join(' | '));}
window.addEventListener('error',function(ev){rec((ev.message||'error')+(ev.filename?' at '+ev.filename+':'+ev.lineno:''));});
window.addEventListener('unhandledrejection',function(ev){rec('unhandled rejection: '+ev.reason);});
var ce=console.error;console.error=function(){rec(Array.prototype.join.call(arguments,' '));return ce.apply(console,arguments);};})();"#;

/// Pan and zoom for every `figure.plot` (offline, no library): drag a box to zoom into it,
/// shift-drag to pan, shift-wheel to zoom about the pointer, double-click to go back. It moves
/// the SVG's `viewBox`, so the picture (ticks and labels too) is magnified, not redrawn; the
/// figure gets `data-zoom="1"` once the handlers are on and `data-zoomed="1"` while zoomed.
const ZOOM_JS: &str = r#"(function(){
var NS='http://www.w3.org/2000/svg';
function pt(svg,x,y){var p=svg.createSVGPoint();p.x=x;p.y=y;return p.matrixTransform(svg.getScreenCTM().inverse());}
function get(svg){var v=svg.viewBox.baseVal;return [v.x,v.y,v.width,v.height];}
function set(fig,svg,v,home){svg.setAttribute('viewBox',v.join(' '));
 if(v.join()==home.join()){fig.removeAttribute('data-zoomed');}else{fig.setAttribute('data-zoomed','1');}}
function setup(fig){
 var svg=fig.querySelector('svg');if(!svg){return;}
 if(!svg.getAttribute('viewBox')){var w=parseFloat(svg.getAttribute('width')),h=parseFloat(svg.getAttribute('height'));
  if(!(w>0&&h>0)){return;}svg.setAttribute('viewBox','0 0 '+w+' '+h);}
 var home=get(svg),drag=null,box=null;
 svg.style.cursor='crosshair';svg.style.touchAction='none';
 svg.addEventListener('pointerdown',function(e){if(e.button!==0){return;}e.preventDefault();
  var p=pt(svg,e.clientX,e.clientY);drag={x:p.x,y:p.y,cx:e.clientX,cy:e.clientY,v:get(svg),pan:e.shiftKey};
  try{svg.setPointerCapture(e.pointerId);}catch(_){}
  if(!drag.pan){box=document.createElementNS(NS,'rect');box.setAttribute('fill','rgba(30,100,200,0.12)');
   box.setAttribute('stroke','#1e64c8');box.setAttribute('vector-effect','non-scaling-stroke');svg.appendChild(box);}});
 svg.addEventListener('pointermove',function(e){if(!drag){return;}
  if(drag.pan){var r=svg.getBoundingClientRect(),v=drag.v,s=Math.max(v[2]/r.width,v[3]/r.height);
   set(fig,svg,[v[0]-(e.clientX-drag.cx)*s,v[1]-(e.clientY-drag.cy)*s,v[2],v[3]],home);return;}
  var p=pt(svg,e.clientX,e.clientY);box.setAttribute('x',Math.min(p.x,drag.x));box.setAttribute('y',Math.min(p.y,drag.y));
  box.setAttribute('width',Math.abs(p.x-drag.x));box.setAttribute('height',Math.abs(p.y-drag.y));});
 svg.addEventListener('pointerup',function(e){if(!drag){return;}
  if(!drag.pan){var p=pt(svg,e.clientX,e.clientY),w=Math.abs(p.x-drag.x),h=Math.abs(p.y-drag.y);box.remove();box=null;
   if(w>home[2]/100&&h>home[3]/100){set(fig,svg,[Math.min(p.x,drag.x),Math.min(p.y,drag.y),w,h],home);}}
  drag=null;});
 svg.addEventListener('wheel',function(e){if(!e.shiftKey){return;}e.preventDefault();
  var d=e.deltaY||e.deltaX,f=d>0?1.25:0.8,p=pt(svg,e.clientX,e.clientY),v=get(svg);
  set(fig,svg,[p.x-(p.x-v[0])*f,p.y-(p.y-v[1])*f,v[2]*f,v[3]*f],home);},{passive:false});
 svg.addEventListener('dblclick',function(){set(fig,svg,home,home);});
 fig.setAttribute('data-zoom','1');
}
document.querySelectorAll('figure.plot').forEach(setup);
})();"#;

/// Draws and animates every `figure.poses` from the JSON beside it (see [`poses::Poses::json`]).
const POSES_JS: &str = r#"(function(){
var NS='http://www.w3.org/2000/svg';
function el(n,a){var x=document.createElementNS(NS,n);for(var k in a){x.setAttribute(k,a[k]);}return x;}
function setup(fig){
 var d=JSON.parse(fig.querySelector('script.poses-data').textContent);
 var n=d.t.length,np=d.panels.length,cols=np==4?2:Math.min(np,3),rows=Math.ceil(np/cols),W=360,H=300,M=18;
 var svg=el('svg',{viewBox:'0 0 '+(cols*W)+' '+(rows*H),width:cols*W,height:rows*H,'class':'poses-svg'});
 svg.appendChild(el('rect',{x:0,y:0,width:cols*W,height:rows*H,fill:'#fff'}));
 var draw=[];
 d.panels.forEach(function(p,i){
  var ox=(i%cols)*W,oy=Math.floor(i/cols)*H,b=p.bounds,bw=Math.max(b[2]-b[0],1e-9),bh=Math.max(b[3]-b[1],1e-9);
  var s=Math.min((W-2*M)/bw,(H-2*M-16)/bh),cx=ox+W/2-s*(b[0]+b[2])/2,cy=oy+16+(H-16)/2+s*(b[1]+b[3])/2;
  function X(x){return (cx+s*x).toFixed(1);}function Y(y){return (cy-s*y).toFixed(1);}
  var t=el('text',{x:ox+8,y:oy+14,'font-size':13,'font-family':'sans-serif'});t.textContent=p.title;svg.appendChild(t);
  svg.appendChild(el('rect',{x:ox+1,y:oy+1,width:W-2,height:H-2,fill:'none',stroke:'#ddd'}));
  var g=p.ground;if(g){svg.appendChild(el('line',{x1:X(g[0]),y1:Y(g[1]),x2:X(g[2]),y2:Y(g[3]),stroke:'#999','stroke-width':1}));}
  svg.appendChild(el('circle',{cx:X(0),cy:Y(0),r:4,fill:'#333'}));
  p.arms.forEach(function(a){
   var trail=el('polyline',{fill:'none',stroke:a.color,'stroke-opacity':0.35,'stroke-width':1,'class':'trail'});
   var line=el('polyline',{fill:'none',stroke:a.color,'stroke-width':a.dashed?2:3,'stroke-linejoin':'round','stroke-linecap':'round','class':'arm'});
   if(a.dashed){line.setAttribute('stroke-dasharray','6,4');}
   svg.appendChild(trail);svg.appendChild(line);
   draw.push(function(k){
    var f=a.frames[k],pts=[];for(var j=0;j+1<f.length;j+=2){pts.push(X(f[j])+','+Y(f[j+1]));}
    line.setAttribute('points',pts.join(' '));
    var tr=[];for(var m=0;m<=k;m++){var q=a.frames[m];tr.push(X(q[q.length-2])+','+Y(q[q.length-1]));}
    trail.setAttribute('points',tr.join(' '));
   });
  });
  if(p.legend){var ly=oy+H-8;p.arms.forEach(function(a,ai){var lx=ox+8+ai*110;
   svg.appendChild(el('line',{x1:lx,y1:ly-4,x2:lx+18,y2:ly-4,stroke:a.color,'stroke-width':2,'stroke-dasharray':a.dashed?'6,4':'none'}));
   var lt=el('text',{x:lx+22,y:ly,'font-size':11,'font-family':'sans-serif'});lt.textContent=a.label;svg.appendChild(lt);});}
 });
 fig.insertBefore(svg,fig.firstChild);
 var slider=fig.querySelector('input[type=range]'),label=fig.querySelector('.time'),btn=fig.querySelector('button');
 slider.max=n-1;
 function show(k){draw.forEach(function(f){f(k);});slider.value=k;label.textContent='t = '+d.t[k].toFixed(2)+' s';fig.setAttribute('data-frame',k);}
 var timer=null,k=0;
 function play(){if(timer){return;}btn.textContent='pause';timer=setInterval(function(){k=(k+1)%n;show(k);},Math.max(20,8000/n));}
 function stop(){clearInterval(timer);timer=null;btn.textContent='play';}
 btn.addEventListener('click',function(){timer?stop():play();});
 slider.addEventListener('input',function(){stop();k=+slider.value;show(k);});
 fig.setAttribute('data-frames',n);
 show(0);
}
document.querySelectorAll('figure.poses').forEach(setup);
document.documentElement.setAttribute('data-ready','1');
})();"#;

/// A page under construction: sections are appended in order, [`Page::write`] finishes it.
pub struct Page {
    title: String,
    nav: Vec<(String, String)>,
    body: String,
    poses: usize,
    /// Whether the line saying how to zoom the plots is on the page.
    zoom_hint: bool,
}

impl Page {
    /// A page titled `title` with `subtitle` under the heading.
    pub fn new(title: &str, subtitle: &str) -> Self {
        let mut body = format!("<h1>{}</h1>\n", esc(title));
        if !subtitle.is_empty() {
            let _ = writeln!(body, r#"<p class="sub">{}</p>"#, esc(subtitle));
        }
        body.push_str("<!--nav-->\n");
        Self { title: title.to_string(), nav: Vec::new(), body, poses: 0, zoom_hint: false }
    }

    /// A section heading (`id` is its anchor, listed in the page's navigation bar).
    pub fn section(&mut self, id: &str, title: &str) {
        self.nav.push((id.to_string(), title.to_string()));
        let _ = writeln!(self.body, r#"<h2 id="{}">{}</h2>"#, esc(id), esc(title));
    }

    /// A sub-heading.
    pub fn heading(&mut self, title: &str) {
        let _ = writeln!(self.body, "<h3>{}</h3>", esc(title));
    }

    /// A paragraph of text.
    pub fn para(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", esc(text));
    }

    /// A two-column table of names and values (text).
    pub fn key_values(&mut self, rows: &[(String, String)]) {
        self.body.push_str(r#"<table class="kv">"#);
        for (k, v) in rows {
            let _ = write!(self.body, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
        }
        self.body.push_str("</table>\n");
    }

    /// A table of text cells (numbers already formatted); `class` on the `<table>`. Over
    /// [`MAX_COLUMNS`] columns it is split so that it fits the page: the leading columns up to
    /// `termination` (or the first) head every part, the others go by joint (the `_N` suffix of
    /// their name, unsuffixed ones first), at most [`MAX_COLUMNS`] columns a part.
    pub fn table(&mut self, class: &str, header: &[String], rows: &[Vec<String>]) {
        self.table_marked(class, header, rows, None);
    }

    /// As [`Page::table`], row `marked` (if any) highlighted (`<tr class="best">`).
    pub fn table_marked(&mut self, class: &str, header: &[String], rows: &[Vec<String>], marked: Option<usize>) {
        for (caption, cols) in column_groups(header) {
            let _ = write!(self.body, r#"<div class="scroll"><table class="{}">"#, esc(class));
            if !caption.is_empty() {
                let _ = write!(self.body, "<caption>{}</caption>", esc(&caption));
            }
            self.body.push_str("<thead><tr>");
            for &i in &cols {
                let _ = write!(self.body, "<th>{}</th>", breakable(&header[i]));
            }
            self.body.push_str("</tr></thead><tbody>\n");
            for (k, r) in rows.iter().enumerate() {
                self.body.push_str(if marked == Some(k) { r#"<tr class="best">"# } else { "<tr>" });
                for &i in &cols {
                    let c = r.get(i).map_or("", String::as_str);
                    let cls = if looks_numeric(c) { r#" class="n""# } else { "" };
                    let _ = write!(self.body, "<td{cls}>{}</td>", esc(c));
                }
                self.body.push_str("</tr>\n");
            }
            self.body.push_str("</tbody></table></div>\n");
        }
    }

    /// A list of links, `(href, text)`, both escaped (relative links to pages beside this one).
    pub fn links(&mut self, links: &[(String, String)]) {
        self.body.push_str(r#"<ul class="links">"#);
        for (href, text) in links {
            let _ = write!(self.body, r#"<li><a href="{}">{}</a></li>"#, esc(href), esc(text));
        }
        self.body.push_str("</ul>\n");
    }

    /// The claims table of `report.json`: claim (and id), paper, ours, criterion, verdict; each row
    /// `data-claim="ID"` and class `holds` or `fails`.
    pub fn claims(&mut self, claims: &[Value]) {
        self.body.push_str(
            r#"<div class="scroll"><table class="claims"><thead><tr><th>verdict</th><th>claim</th><th>paper</th><th>ours</th><th>criterion</th></tr></thead><tbody>"#,
        );
        self.body.push('\n');
        for c in claims {
            let holds = c.get("holds").and_then(Value::as_bool).unwrap_or(false);
            let id = c.get("id").and_then(Value::as_str).unwrap_or("");
            let text = |k: &str| c.get(k).and_then(Value::as_str).unwrap_or("");
            let _ = writeln!(
                self.body,
                r#"<tr class="{cls}" data-claim="{id}" data-verdict="{cls}"><td class="verdict">{verdict}</td><td>{claim}<br><span class="muted">{id}</span></td><td>{paper}</td><td>{ours}</td><td>{criterion}</td></tr>"#,
                cls = if holds { "holds" } else { "fails" },
                verdict = if holds { "holds" } else { "FAILS" },
                id = esc(id),
                claim = esc(text("claim")),
                paper = inline(c.get("paper").unwrap_or(&Value::Null)),
                ours = inline(c.get("ours").unwrap_or(&Value::Null)),
                criterion = esc(text("criterion")),
            );
        }
        self.body.push_str("</tbody></table></div>\n");
    }

    /// Any JSON value as HTML: an array of run metrics as the per-joint metrics table, another
    /// array of objects as a table (nested objects as `a.b` columns), an object as a table of its
    /// keys, a scalar as text.
    pub fn value(&mut self, v: &Value) {
        self.body.push_str(&block(v));
        self.body.push('\n');
    }

    /// `notes` of a report as a list.
    pub fn notes(&mut self, notes: &[Value]) {
        self.body.push_str("<ul>");
        for n in notes {
            let _ = write!(self.body, "<li>{}</li>", esc(&numfmt::json(n)));
        }
        self.body.push_str("</ul>\n");
    }

    /// Text shown as it is (a resolved scenario), folded.
    pub fn folded_text(&mut self, summary: &str, text: &str) {
        let _ = writeln!(self.body, "<details><summary>{}</summary><pre>{}</pre></details>", esc(summary), esc(text));
    }

    /// Inlines the SVG plots under `dir` (any depth) modified at or after `since` (what [`start`]
    /// returned: a reused folder's older plots are not this run's), grouped by folder: the top
    /// folder and the `compare*` folders open, the others folded. Returns how many.
    pub fn plots(&mut self, dir: &Path, since: SystemTime) -> Result<usize> {
        let files = svg_files(dir, since)?;
        let mut groups: Vec<(String, Vec<PathBuf>)> = Vec::new();
        for f in files {
            let rel = f.strip_prefix(dir).unwrap_or(&f);
            let group = rel.parent().map(|p| p.to_string_lossy().replace('\\', "/")).unwrap_or_default();
            match groups.iter_mut().find(|(g, _)| *g == group) {
                Some((_, v)) => v.push(f),
                None => groups.push((group, vec![f])),
            }
        }
        let rank = |g: &str| match g {
            "" => 0,
            g if g.starts_with("compare") => 1,
            _ => 2,
        };
        groups.sort_by(|a, b| (rank(&a.0), &a.0).cmp(&(rank(&b.0), &b.0)));
        if !groups.is_empty() {
            self.zoom_hint();
        }
        let mut count = 0;
        for (group, files) in &groups {
            let open = if rank(group) < 2 { " open" } else { "" };
            let name = if group.is_empty() { "this folder".to_string() } else { format!("{group}/") };
            let _ = writeln!(
                self.body,
                r#"<details class="plot-group"{open}><summary>{} ({} plots)</summary><div class="plots">"#,
                esc(&name),
                files.len()
            );
            for f in files {
                let svg = std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
                let rel = f.strip_prefix(dir).unwrap_or(f).to_string_lossy().replace('\\', "/");
                let _ = writeln!(
                    self.body,
                    r#"<figure class="plot" data-src="{r}">{}<figcaption>{r}</figcaption></figure>"#,
                    strip_prolog(&svg),
                    r = esc(&rel)
                );
                count += 1;
            }
            self.body.push_str("</div></details>\n");
        }
        if count == 0 {
            self.para("No plots were drawn by this command.");
        }
        Ok(count)
    }

    /// Inlines the SVG files `files` (under `dir`) as one block of plots, each `figure.plot` with
    /// `class` added. Returns how many.
    pub fn figures(&mut self, dir: &Path, files: &[PathBuf], class: &str) -> Result<usize> {
        if files.is_empty() {
            self.para("No plot: no draw has a value.");
            return Ok(0);
        }
        self.zoom_hint();
        self.body.push_str(r#"<div class="plots">"#);
        for f in files {
            let svg = std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
            let rel = f.strip_prefix(dir).unwrap_or(f).to_string_lossy().replace('\\', "/");
            let _ = writeln!(
                self.body,
                r#"<figure class="plot {c}" data-src="{r}">{}<figcaption>{r}</figcaption></figure>"#,
                strip_prolog(&svg),
                c = esc(class),
                r = esc(&rel)
            );
        }
        self.body.push_str("</div>\n");
        Ok(files.len())
    }

    /// Once per page, before the first plots: how to zoom them ([`ZOOM_JS`]).
    fn zoom_hint(&mut self) {
        if !self.zoom_hint {
            self.body.push_str(
                "<p class=\"zoom-hint\">Plots: drag a box to zoom in, shift-drag to pan, shift-wheel to zoom about the pointer, double-click to reset.</p>\n",
            );
            self.zoom_hint = true;
        }
    }

    /// An animation of successive poses (a stick figure per arm, a slider and play/pause).
    pub fn poses(&mut self, p: &Poses) {
        if p.panels.is_empty() || p.t.is_empty() {
            return;
        }
        let json = p.json().to_string().replace('<', "\\u003c").replace('>', "\\u003e").replace('&', "\\u0026");
        let _ = writeln!(
            self.body,
            r#"<figure class="poses" id="poses-{i}"><div class="controls"><button type="button">play</button><input type="range" min="0" max="0" value="0" aria-label="time"><span class="time"></span></div><figcaption>{cap}</figcaption><script type="application/json" class="poses-data">{json}</script></figure>"#,
            i = self.poses,
            cap = esc(&p.title),
        );
        self.poses += 1;
    }

    /// The finished page.
    pub fn finish(self) -> String {
        let nav: String =
            self.nav.iter().map(|(id, t)| format!(r##"<a href="#{}">{}</a>"##, esc(id), esc(t))).collect();
        let body = self.body.replacen("<!--nav-->", &format!("<nav>{nav}</nav>"), 1);
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<script>{ERROR_HOOK}</script>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}<script>{ZOOM_JS}</script>\n<script>{POSES_JS}</script>\n</body>\n</html>\n",
            esc(&self.title)
        )
    }

    /// Writes the finished page to `dir/report.html` (under a temporary name, then renamed).
    pub fn write(self, dir: &Path) -> Result<PathBuf> {
        let path = dir.join(FILE);
        crate::stream::write_atomic(&path, self.finish())?;
        Ok(path)
    }
}

/// Most columns of one table of [`Page::table`].
pub const MAX_COLUMNS: usize = 14;

/// The parts of a table of [`Page::table`]: a caption and the column indices of each.
fn column_groups(header: &[String]) -> Vec<(String, Vec<usize>)> {
    if header.len() <= MAX_COLUMNS {
        return vec![(String::new(), (0..header.len()).collect())];
    }
    let keys = header.iter().position(|h| h == "termination").map_or(1, |i| i + 1).min(MAX_COLUMNS / 2);
    let joint = |h: &str| h.rsplit_once('_').and_then(|(_, j)| j.parse::<usize>().ok());
    let mut groups: Vec<(Option<usize>, Vec<usize>)> = Vec::new();
    for (i, h) in header.iter().enumerate().skip(keys) {
        let j = joint(h);
        match groups.iter_mut().find(|(g, _)| *g == j) {
            Some((_, v)) => v.push(i),
            None => groups.push((j, vec![i])),
        }
    }
    groups.sort_by_key(|(j, _)| j.map_or(0, |j| j + 1));
    let per = MAX_COLUMNS - keys;
    let mut out = Vec::new();
    for (j, cols) in groups {
        let name = j.map_or("other columns".to_string(), |j| format!("joint {j} (columns ending _{j})"));
        let parts = cols.len().div_ceil(per);
        for (k, chunk) in cols.chunks(per).enumerate() {
            let caption = if parts > 1 { format!("{name}, part {} of {parts}", k + 1) } else { name.clone() };
            out.push((caption, (0..keys).chain(chunk.iter().copied()).collect()));
        }
    }
    out
}

/// A header name, escaped, with a line-break opportunity after each `_` and `.` (long metric
/// names wrap there rather than anywhere).
fn breakable(name: &str) -> String {
    esc(name).replace('_', "_<wbr>").replace('.', ".<wbr>")
}

/// Whether a cell's text is a number (right-aligned).
fn looks_numeric(s: &str) -> bool {
    !s.is_empty() && s.parse::<f64>().is_ok()
}

/// Drops an XML declaration or doctype before the `<svg` element.
fn strip_prolog(svg: &str) -> &str {
    svg.find("<svg").map_or(svg, |i| &svg[i..]).trim_end()
}

/// The SVG files under `dir` modified at or after `since`, sorted by path; within a command's
/// output folder, only those the command wrote itself (a file someone else put there is never
/// inlined).
fn svg_files(dir: &Path, since: SystemTime) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            let Ok(meta) = e.metadata() else { continue };
            if meta.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "svg")
                && meta.modified().is_ok_and(|m| m >= since)
                && crate::outdir::written_now(&p) != Some(false)
            {
                out.push(p);
            }
        }
    }
    out.sort_by_key(|p| natural_key(p));
    Ok(out)
}

/// Sort key that orders `tracking_2` before `tracking_10`.
fn natural_key(p: &Path) -> Vec<(String, u64)> {
    let s = p.to_string_lossy();
    let mut out = Vec::new();
    let (mut text, mut digits) = (String::new(), String::new());
    for c in s.chars() {
        if c.is_ascii_digit() {
            digits.push(c);
        } else {
            if !digits.is_empty() {
                out.push((std::mem::take(&mut text), digits.parse().unwrap_or(u64::MAX)));
                digits.clear();
            }
            text.push(c);
        }
    }
    out.push((text, digits.parse().unwrap_or(0)));
    out
}

// ---- JSON to HTML --------------------------------------------------------------------------

fn is_scalar(v: &Value) -> bool {
    !matches!(v, Value::Array(_) | Value::Object(_))
}

/// A value inside a table cell, as HTML.
fn inline(v: &Value) -> String {
    match v {
        Value::Null => r#"<span class="muted">null</span>"#.into(),
        Value::Array(a) if a.iter().all(is_scalar) => {
            if a.iter().all(Value::is_string) {
                esc(&a.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(", "))
            } else {
                esc(&numfmt::json(v))
            }
        }
        Value::Array(a) if a.iter().all(Value::is_object) => table_of(a),
        Value::Array(a) => esc(&format!("[{}]", a.iter().map(numfmt::json).collect::<Vec<_>>().join(", "))),
        Value::Object(m) => {
            m.iter().map(|(k, v)| format!("{}: {}", esc(k), inline(v))).collect::<Vec<_>>().join("<br>")
        }
        other => esc(&numfmt::json(other)),
    }
}

/// A value as a block of HTML (see [`Page::value`]).
fn block(v: &Value) -> String {
    match v {
        Value::Array(a) if !a.is_empty() && a.iter().all(is_run_metrics) => metrics_table(a),
        Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_object) => table_of(a),
        // Rows of like records keyed by name (summary.json's `metrics`: per column its count,
        // quantiles, …): one table, a row per key.
        Value::Object(m) if m.len() > 1 && m.values().all(is_flat_record) => {
            let rows: Vec<Value> = m
                .iter()
                .map(|(k, v)| {
                    let mut row = serde_json::Map::new();
                    row.insert("name".into(), Value::String(k.clone()));
                    row.extend(v.as_object().into_iter().flatten().map(|(a, b)| (a.clone(), b.clone())));
                    Value::Object(row)
                })
                .collect();
            table_of(&rows)
        }
        Value::Object(m) => {
            let mut s = String::from(r#"<table class="kv">"#);
            for (k, v) in m {
                let cell = if is_scalar(v) { inline(v) } else { block(v) };
                let _ = write!(s, "<tr><th>{}</th><td>{cell}</td></tr>", esc(k));
            }
            s.push_str("</table>");
            s
        }
        other => format!("<p>{}</p>", inline(other)),
    }
}

/// An object of scalars and arrays of scalars.
fn is_flat_record(v: &Value) -> bool {
    v.as_object().is_some_and(|o| {
        !o.is_empty() && o.values().all(|x| is_scalar(x) || matches!(x, Value::Array(a) if a.iter().all(is_scalar)))
    })
}

/// Flattens an object into `(column, value)`: nested objects as `a.b` columns.
fn flatten<'a>(prefix: &str, v: &'a Value, out: &mut Vec<(String, &'a Value)>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&name, x, out);
            }
        }
        other => out.push((prefix.to_string(), other)),
    }
}

/// Columns first: `label`/`name`/`run`/`id` and similar identifiers, then the rest in key order.
fn column_rank(c: &str) -> usize {
    ["label", "name", "run", "scenario", "id", "arm", "operator", "joint", "parameter", "delay_ms", "idz"]
        .iter()
        .position(|k| *k == c)
        .unwrap_or(usize::MAX)
}

/// An array of objects as a table; over 24 columns (a whole resolved scenario per row), each
/// item folded as pretty JSON instead.
fn table_of(items: &[Value]) -> String {
    let rows: Vec<Vec<(String, &Value)>> = items
        .iter()
        .map(|it| {
            let mut r = Vec::new();
            flatten("", it, &mut r);
            r
        })
        .collect();
    let mut cols: Vec<String> = Vec::new();
    for r in &rows {
        for (c, _) in r {
            if !cols.contains(c) {
                cols.push(c.clone());
            }
        }
    }
    if cols.len() > 24 {
        return items
            .iter()
            .map(|it| {
                let title = ["name", "file", "label", "scenario"]
                    .iter()
                    .find_map(|k| it.get(k).and_then(Value::as_str))
                    .unwrap_or("item");
                format!(
                    "<details><summary>{}</summary><pre>{}</pre></details>",
                    esc(title),
                    esc(&serde_json::to_string_pretty(it).unwrap_or_default())
                )
            })
            .collect();
    }
    // A key that is an object in some rows and null in others (`torque`) shows as its `a.b`
    // columns only.
    let dotted: Vec<String> = cols.iter().filter_map(|c| c.rsplit_once('.').map(|(p, _)| p.to_string())).collect();
    cols.retain(|c| {
        !(dotted.iter().any(|p| p == c || p.starts_with(&format!("{c}.")))
            && rows.iter().all(|r| r.iter().all(|(k, v)| k != c || v.is_null())))
    });
    cols.sort_by_key(|c| column_rank(c));
    let mut s = String::from(r#"<div class="scroll"><table><thead><tr>"#);
    for c in &cols {
        let _ = write!(s, "<th>{}</th>", esc(c));
    }
    s.push_str("</tr></thead><tbody>");
    for r in &rows {
        s.push_str("<tr>");
        for c in &cols {
            match r.iter().find(|(k, _)| k == c) {
                Some((_, v)) => {
                    let cls = if v.is_number() { r#" class="n""# } else { "" };
                    let _ = write!(s, "<td{cls}>{}</td>", inline(v));
                }
                None => s.push_str("<td></td>"),
            }
        }
        s.push_str("</tr>");
    }
    s.push_str("</tbody></table></div>");
    s
}

/// Whether `v` is a run's metrics (metrics.json of an arm run: `scenario` and per-joint `joints`).
fn is_run_metrics(v: &Value) -> bool {
    v.get("scenario").is_some_and(Value::is_string)
        && v.get("joints").and_then(Value::as_array).is_some_and(|j| j.iter().all(Value::is_object))
}

/// Per-joint metrics of several runs: one row per run and joint; any other key of a run (e.g.
/// `study.dead_zone_estimation`) in a table below.
fn metrics_table(runs: &[Value]) -> String {
    let mut cols: Vec<String> = Vec::new();
    for r in runs {
        for j in r["joints"].as_array().into_iter().flatten() {
            for k in j.as_object().into_iter().flat_map(|m| m.keys()) {
                if k != "joint" && !cols.contains(k) {
                    cols.push(k.clone());
                }
            }
        }
    }
    let order = crate::any::METRICS;
    cols.sort_by_key(|c| order.iter().position(|m| m == c).unwrap_or(order.len()));
    let mut s = String::from(
        r#"<div class="scroll"><table class="metrics"><thead><tr><th>run</th><th>controller</th><th>joint</th>"#,
    );
    for c in &cols {
        let _ = write!(s, "<th>{}</th>", esc(c));
    }
    s.push_str("<th>termination</th></tr></thead><tbody>");
    let mut extra = Vec::new();
    for r in runs {
        let name = r["scenario"].as_str().unwrap_or("");
        for j in r["joints"].as_array().into_iter().flatten() {
            let _ = write!(
                s,
                "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td>",
                esc(name),
                esc(r.get("controller").and_then(Value::as_str).unwrap_or("")),
                inline(&j["joint"])
            );
            for c in &cols {
                match j.get(c) {
                    Some(Value::Null) if c == "convergence_time_s" => s.push_str(r#"<td class="n muted">never</td>"#),
                    Some(v) => {
                        let _ = write!(s, r#"<td class="n">{}</td>"#, inline(v));
                    }
                    None => s.push_str("<td></td>"),
                }
            }
            let term = r.get("termination").and_then(Value::as_str).unwrap_or("");
            let _ = write!(s, "<td>{}</td></tr>", esc(term));
        }
        if let Some(m) = r.as_object() {
            let rest: serde_json::Map<String, Value> = m
                .iter()
                .filter(|(k, _)| {
                    !["scenario", "controller", "joints", "termination", "duration_s"].contains(&k.as_str())
                })
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            if !rest.is_empty() {
                let mut row = serde_json::Map::new();
                row.insert("run".into(), Value::String(name.to_string()));
                row.extend(rest);
                extra.push(Value::Object(row));
            }
        }
    }
    s.push_str("</tbody></table></div>");
    if !extra.is_empty() {
        s.push_str(&table_of(&extra));
    }
    s
}

// ---- the commands' pages -------------------------------------------------------------------

/// Name/value rows of a resolved scenario (TOML text): its top-level values and the `kind` of
/// each table (`plant.kind`, `controller.kind`, `estimator.kind`, …) and the `timing` values.
pub fn scenario_summary(toml_text: &str) -> Vec<(String, String)> {
    let Ok(t) = toml::from_str::<toml::Table>(toml_text) else { return Vec::new() };
    let show = |v: &toml::Value| match v {
        toml::Value::Float(x) => numfmt::num(*x),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut rows = Vec::new();
    for (k, v) in &t {
        match v {
            toml::Value::Table(sub) => {
                if let Some(kind) = sub.get("kind") {
                    rows.push((format!("{k}.kind"), show(kind)));
                }
                if let Some(file) = sub.get("file") {
                    rows.push((format!("{k}.file"), show(file)));
                }
                if k == "timing" {
                    for (tk, tv) in
                        sub.iter().filter(|(_, v)| !matches!(v, toml::Value::Table(_) | toml::Value::Array(_)))
                    {
                        rows.push((format!("timing.{tk}"), show(tv)));
                    }
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| matches!(x, toml::Value::Table(_))) => {
                rows.push((k.clone(), format!("{} entries", a.len())));
            }
            other => rows.push((k.clone(), show(other))),
        }
    }
    rows
}

/// `report.html` of `dzlab run` (and `dzlab pil`-like single runs): the scenario, the metrics,
/// the plots written since `since`, the poses.
pub struct RunPage<'a> {
    /// Scenario name.
    pub name: &'a str,
    /// The scenario file as given.
    pub file: &'a str,
    /// The resolved scenario (TOML).
    pub resolved: &'a str,
    /// How it stopped, in words.
    pub termination: String,
    /// metrics.json's content.
    pub metrics: Value,
    /// Successive poses, for arms.
    pub poses: Option<Poses>,
}

/// Writes `report.html` of one run into `dir`.
pub fn write_run(dir: &Path, run: &RunPage, since: SystemTime) -> Result<PathBuf> {
    write_run_with(dir, run, since, None)
}

/// [`write_run`] with one more section (`id`, title, content) after the metrics.
fn write_run_with(
    dir: &Path,
    run: &RunPage,
    since: SystemTime,
    extra: Option<(&str, &str, &Value)>,
) -> Result<PathBuf> {
    let mut p = Page::new(&format!("dzlab run: {}", run.name), &format!("scenario file {}", run.file));
    p.section("scenario", "Scenario");
    let mut rows = vec![("termination".to_string(), run.termination.clone())];
    rows.extend(scenario_summary(run.resolved));
    p.key_values(&rows);
    p.folded_text("scenario.resolved.toml", run.resolved);
    p.section("metrics", "Metrics");
    match &run.metrics {
        m if is_run_metrics(m) => p.value(&Value::Array(vec![m.clone()])),
        m => p.value(m),
    }
    if let Some((id, title, v)) = extra {
        p.section(id, title);
        p.value(v);
    }
    if let Some(poses) = &run.poses {
        p.section("poses", "Successive poses");
        p.poses(poses);
    }
    p.section("plots", "Plots");
    p.plots(dir, since)?;
    p.write(dir)
}

/// Writes `report.html` of `dzlab compare` into `dir`: every run's metrics (`metrics`, the
/// side-by-side metrics.json), the runs' scenarios, the overlay plots and each run's poses.
fn write_compare(
    dir: &Path,
    runs: &[(&str, String)],
    metrics: &[Value],
    poses: Option<Poses>,
    since: SystemTime,
) -> Result<PathBuf> {
    let names: Vec<&str> = runs.iter().map(|(n, _)| *n).collect();
    let mut p = Page::new("dzlab compare", &names.join(" vs "));
    p.section("metrics", "Metrics");
    p.value(&Value::Array(metrics.to_vec()));
    p.section("scenarios", "Scenarios");
    for (name, resolved) in runs {
        p.heading(name);
        p.key_values(&scenario_summary(resolved));
        p.folded_text("scenario.resolved.toml", resolved);
    }
    if let Some(poses) = &poses {
        p.section("poses", "Successive poses");
        p.poses(poses);
    }
    p.section("plots", "Plots");
    p.plots(dir, since)?;
    p.write(dir)
}

/// Writes `report.html` of `dzlab sweep` into `dir`: the axes and sweep.csv's table (numbers to
/// their meaningful digits), and any plots written since `since` (`--traces` folders).
pub fn write_sweep(
    dir: &Path,
    file: &str,
    grid: &crate::sweep::Grid,
    total: usize,
    since: SystemTime,
) -> Result<PathBuf> {
    let subtitle = if grid.rows.len() == total {
        format!("scenario file {file}, {total} runs")
    } else {
        format!(
            "scenario file {file}: interrupted, {} of {total} runs finished (continue with --resume)",
            grid.rows.len()
        )
    };
    let mut p = Page::new("dzlab sweep", &subtitle);
    p.section("axes", "Axes");
    let axes: Vec<(String, String)> = grid.axes.iter().map(|(k, v)| (k.clone(), v.join(", "))).collect();
    p.key_values(&axes);
    p.section("runs", "Runs (sweep.csv)");
    let records = grid.csv_records();
    if let Some((header, rows)) = records.split_first() {
        let rows: Vec<Vec<String>> = rows.iter().map(|r| r.iter().map(|c| numfmt::text(c)).collect()).collect();
        p.table("sweep", header, &rows);
    }
    if !svg_files(dir, since)?.is_empty() {
        p.section("plots", "Plots");
        p.plots(dir, since)?;
    }
    p.write(dir)
}

/// What report.html of `dzlab montecarlo` shows.
pub struct McPage<'a> {
    /// The scenario file as given.
    pub file: &'a str,
    /// summary.json's content.
    pub summary: &'a Value,
    /// The summary as printed.
    pub summary_text: &'a str,
    /// The failure rate (`count`, `of`, `rate`, `ci95` as summary.json's rates): the draws whose
    /// termination is not `completed`, over all draws.
    pub failure: Value,
    /// The failed draws, in draw order.
    pub failed: &'a [crate::montecarlo::FailedDraw],
    /// The histograms' SVG files (one per metric).
    pub histograms: &'a [PathBuf],
    /// The failure scatters' SVG files (one per drawn parameter).
    pub scatters: &'a [PathBuf],
}

/// Failed draws listed on the page at most (the others are in montecarlo.csv).
const MAX_FAILED_LISTED: usize = 500;

/// Writes `report.html` of `dzlab montecarlo` into `dir`: the printed summary, the failure rate
/// with its 95 % Wilson interval, failure against each drawn parameter, a histogram of each
/// metric, the failed draws with the command that reruns each, and summary.json's content.
pub fn write_montecarlo(dir: &Path, mc: &McPage) -> Result<PathBuf> {
    let mut p = Page::new("dzlab montecarlo", &format!("scenario file {}", mc.file));
    p.section("summary", "Summary");
    let _ = writeln!(p.body, "<pre>{}</pre>", esc(mc.summary_text));
    p.section("failure", "Failure rate");
    let f = &mc.failure;
    let mut kinds: Vec<(String, usize)> = Vec::new();
    for d in mc.failed {
        match kinds.iter_mut().find(|(k, _)| *k == d.termination) {
            Some((_, n)) => *n += 1,
            None => kinds.push((d.termination.clone(), 1)),
        }
    }
    let kinds = if kinds.is_empty() {
        String::new()
    } else {
        format!(" ({})", kinds.iter().map(|(k, n)| format!("{k}: {n}")).collect::<Vec<_>>().join(", "))
    };
    let ci = f["ci95"].as_array().map_or("-".to_string(), |a| {
        format!("[{:.4}, {:.4}]", a[0].as_f64().unwrap_or(f64::NAN), a[1].as_f64().unwrap_or(f64::NAN))
    });
    let rate = f["rate"].as_f64().map_or("-".to_string(), |r| format!("{r:.4}"));
    let _ = writeln!(
        p.body,
        r#"<p class="failure-rate" data-failed="{k}" data-draws="{n}">{k} of {n} draws failed{kinds}: failure rate <b>{rate}</b>, 95 % Wilson score interval <b>{ci}</b>. A draw fails when its run does not complete (it diverged, went non-finite, or its drawn scenario is invalid).</p>"#,
        k = f["count"],
        n = f["of"],
        kinds = esc(&kinds),
    );
    p.section("failure-vs", "Failure vs each drawn parameter");
    p.figures(dir, mc.scatters, "failure-scatter")?;
    p.section("histograms", "Histograms of the metrics");
    p.para("Over the draws that ran and have a value (a convergence time: the draws that converged).");
    p.figures(dir, mc.histograms, "histogram")?;
    p.section("failed", "Failed draws");
    if mc.failed.is_empty() {
        p.para("No draw failed.");
    } else {
        p.body.push_str(
            r#"<div class="scroll"><table class="failed"><thead><tr><th>draw</th><th>termination</th><th>why</th><th>rerun it alone, with its trace</th></tr></thead><tbody>"#,
        );
        for d in mc.failed.iter().take(MAX_FAILED_LISTED) {
            let _ = write!(
                p.body,
                r#"<tr data-draw="{}"><td class="n">{}</td><td>{}</td><td>{}</td><td><code>{}</code></td></tr>"#,
                d.draw,
                d.draw,
                esc(&d.termination),
                esc(&d.why),
                esc(&d.command)
            );
        }
        p.body.push_str("</tbody></table></div>\n");
        if mc.failed.len() > MAX_FAILED_LISTED {
            p.para(&format!(
                "The first {MAX_FAILED_LISTED} of {} failed draws are listed; montecarlo.csv has every draw.",
                mc.failed.len()
            ));
        }
    }
    p.section("details", "summary.json");
    p.value(mc.summary);
    p.write(dir)
}

/// Writes `report.html` of `dzlab run` of an arm scenario (`file` as given) into `dir`.
pub fn write_arm_run(dir: &Path, file: &str, f: &crate::Finished, since: SystemTime) -> Result<PathBuf> {
    write_arm_run_with(dir, file, f, since, None)
}

/// Writes `report.html` of `dzlab pil` into `dir`: the page of [`write_arm_run`] with a section
/// on the link and the board's cost per step (`pil.json`'s content).
pub fn write_pil_run(dir: &Path, file: &str, f: &crate::Finished, pil: &Value, since: SystemTime) -> Result<PathBuf> {
    write_arm_run_with(dir, file, f, since, Some(("pil", "Link and board cost (pil.json)", pil)))
}

fn write_arm_run_with(
    dir: &Path,
    file: &str,
    f: &crate::Finished,
    since: SystemTime,
    extra: Option<(&str, &str, &Value)>,
) -> Result<PathBuf> {
    let kin = poses::Kinematics::of(&f.scenario, file);
    let poses = kin.as_ref().and_then(|k| {
        poses::arm_runs(
            "Successive poses: the arm (blue) and its reference (grey, dashed)",
            &[(&f.scenario.name, k, &f.output.trace)],
        )
    });
    let page = RunPage {
        name: &f.scenario.name,
        file,
        resolved: &f.scenario.to_toml(),
        termination: f.output.termination.describe(),
        metrics: serde_json::to_value(&f.metrics)?,
        poses,
    };
    write_run_with(dir, &page, since, extra)
}

/// Writes `report.html` of `dzlab compare` of `runs` (from the files `paths`, in order; their
/// side-by-side `metrics`) into `dir`.
pub fn write_compare_runs(
    dir: &Path,
    paths: &[PathBuf],
    runs: &[crate::any::AnyRun],
    metrics: &[Value],
    since: SystemTime,
) -> Result<PathBuf> {
    use crate::any::AnyRun;
    let resolved: Vec<(&str, String)> = runs
        .iter()
        .map(|r| {
            let toml = match r {
                AnyRun::Arm(f) => f.scenario.to_toml(),
                AnyRun::Teleop { scenario, .. } => scenario.to_toml(),
            };
            (r.name(), toml)
        })
        .collect();
    let kins: Vec<Option<poses::Kinematics>> = runs
        .iter()
        .zip(paths)
        .map(|(r, p)| match r {
            AnyRun::Arm(f) => poses::Kinematics::of(&f.scenario, &p.display().to_string()),
            AnyRun::Teleop { .. } => None,
        })
        .collect();
    let arms: Vec<(&str, &poses::Kinematics, &dzlab_sim::Trace)> =
        runs.iter().zip(&kins).filter_map(|(r, k)| k.as_ref().map(|k| (r.name(), k, r.trace()))).collect();
    let teleops: Vec<(&str, &dzlab_sim::Trace, f64, f64)> = runs
        .iter()
        .filter_map(|r| match r {
            AnyRun::Teleop { scenario, run, .. } => Some((r.name(), &run.trace, scenario.plant.l1, scenario.plant.l2)),
            AnyRun::Arm(_) => None,
        })
        .collect();
    let poses = if !arms.is_empty() {
        poses::arm_runs("Successive poses: each arm (blue) and its reference (grey, dashed)", &arms)
    } else {
        teleops.first().and_then(|&(_, _, l1, l2)| {
            let pairs: Vec<(&str, &dzlab_sim::Trace)> = teleops.iter().map(|&(n, t, _, _)| (n, t)).collect();
            poses::teleop("Successive poses: master (blue) and slave (red, dashed)", l1, l2, &pairs)
        })
    };
    write_compare(dir, &resolved, metrics, poses, since)
}

/// Writes `report.html` of `dzlab reproduce` into `dir` from `report` (report.json's content):
/// the study, the claims, the runs' metrics, the sensitivity and every other section, the notes,
/// the poses and the plots written since `since`.
pub fn write_study(dir: &Path, report: &Value, poses: &[Poses], since: SystemTime) -> Result<PathBuf> {
    let study = report.get("study").and_then(Value::as_str).unwrap_or("study");
    let paper = report.get("paper").and_then(Value::as_str).unwrap_or("");
    let mut p = Page::new(&format!("dzlab reproduce {study}"), paper);
    p.section("summary", "Summary");
    let mut rows = Vec::new();
    for k in ["claims_held", "verdict"] {
        if let Some(v) = report.get(k) {
            rows.push((k.to_string(), numfmt::json(v)));
        }
    }
    if let Some(m) = report.as_object() {
        for (k, v) in m {
            let skip =
                ["study", "paper", "claims_held", "verdict", "notes"].contains(&k.as_str()) || k.contains("wall_time");
            if skip {
                continue;
            }
            if is_scalar(v) || matches!(v, Value::Array(a) if a.iter().all(is_scalar)) {
                rows.push((k.clone(), numfmt::json(v)));
            }
        }
    }
    if let Some(t) = report.get("wall_time_s").and_then(Value::as_f64) {
        rows.push(("wall time [s]".into(), numfmt::num_sig(t, 3)));
    }
    p.key_values(&rows);
    if let Some(c) = report.get("claims").and_then(Value::as_array) {
        p.section("claims", "Claims: paper vs ours");
        p.claims(c);
    }
    if let Some(runs) = report.get("runs") {
        p.section("runs", "Runs: metrics");
        p.value(runs);
    }
    let known = ["study", "paper", "claims", "claims_held", "runs", "sensitivity", "notes", "verdict", "set"];
    if let Some(m) = report.as_object() {
        for (k, v) in m.iter().filter(|(k, v)| !known.contains(&k.as_str()) && !is_scalar(v)) {
            if matches!(v, Value::Array(a) if a.iter().all(is_scalar)) {
                continue;
            }
            p.section(k, k);
            p.value(v);
        }
    }
    if let Some(s) = report.get("sensitivity") {
        p.section("sensitivity", "Sensitivity");
        for k in ["base", "what"] {
            if let Some(v) = s.get(k) {
                p.para(&format!("{k}: {}", numfmt::json(v)));
            }
        }
        match s.get("variants") {
            Some(v) => p.value(v),
            None => p.value(s),
        }
        // Study A's 2×2 of width convention × G1 form: each claim's verdict per pair, and the
        // choice (or pair of choices) that decides each flipped claim.
        if let Some(t) = s.get("width_convention_x_g1_form") {
            p.para("Width convention × G1 form: every run under each pair of choices, each claim's verdict per pair.");
            if let Some(w) = t.get("what") {
                p.para(&numfmt::json(w));
            }
            if let Some(cs) = t.get("combinations").and_then(Value::as_array) {
                let rows: Vec<Value> = cs
                    .iter()
                    .map(|c| {
                        let mut row = serde_json::Map::new();
                        row.insert("width_convention".into(), c["width_convention"].clone());
                        row.insert("g1_form".into(), c["g1_form"].clone());
                        row.insert("is_default".into(), c["is_default"].clone());
                        for v in c["claims"].as_array().into_iter().flatten() {
                            let id = v["claim"].as_str().unwrap_or_default().to_string();
                            let verdict = if v["holds"] == Value::Bool(true) { "holds" } else { "fails" };
                            row.insert(id, Value::String(verdict.into()));
                        }
                        Value::Object(row)
                    })
                    .collect();
                p.value(&Value::Array(rows));
            }
            match t.get("flipped").and_then(Value::as_array) {
                Some(f) if !f.is_empty() => {
                    p.para("Flipped claims and the choice that decides each:");
                    p.value(&Value::Array(f.clone()));
                }
                _ => p.para("No claim's verdict differs between the four pairs."),
            }
        }
    }
    if let Some(n) = report.get("notes").and_then(Value::as_array) {
        p.section("notes", "Notes");
        p.notes(n);
    }
    if !poses.is_empty() {
        p.section("poses", "Successive poses");
        for ps in poses {
            p.poses(ps);
        }
    }
    p.section("plots", "Plots");
    p.plots(dir, since)?;
    p.write(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn text_is_escaped() {
        assert_eq!(esc(r#"<a href="x">&'"#), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
        let mut p = Page::new("<script>alert(1)</script>", "a & b");
        p.claims(&[json!({"id": "x\"y", "claim": "<b>", "paper": 1.0, "ours": {"v": 0.7010000000000001}, "criterion": "c", "holds": true})]);
        let html = p.finish();
        assert!(!html.contains("<script>alert"));
        assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
        assert!(html.contains(r#"data-claim="x&quot;y""#));
        assert!(html.contains("v: 0.701"));
        assert!(html.contains(r#"<tr class="holds""#));
    }

    #[test]
    fn wide_tables_split_by_joint_under_their_key_columns() {
        let h = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let narrow = h(&["run", "a", "termination", "x_1"]);
        assert_eq!(column_groups(&narrow), vec![(String::new(), vec![0, 1, 2, 3])]);
        // 3 key columns, 1 unsuffixed, 7 of joint 1, 7 of joint 2: 18 > 14 columns.
        let mut wide = h(&["run", "a", "termination", "wall"]);
        for j in 1..=2 {
            wide.extend((0..7).map(|k| format!("m{k}_{j}")));
        }
        let g = column_groups(&wide);
        assert_eq!(g.len(), 3, "{g:?}");
        assert_eq!(g[0], ("other columns".to_string(), vec![0, 1, 2, 3]));
        assert_eq!(g[1].1, [0, 1, 2].into_iter().chain(4..11).collect::<Vec<_>>());
        assert!(g[2].0.starts_with("joint 2"));
        // Every column in exactly one part besides the keys, none over the limit.
        let mut seen: Vec<usize> = g.iter().flat_map(|(_, c)| c.iter().copied().filter(|&i| i > 2)).collect();
        seen.sort_unstable();
        assert_eq!(seen, (3..wide.len()).collect::<Vec<_>>());
        assert!(g.iter().all(|(_, c)| c.len() <= MAX_COLUMNS));
        // A joint with more columns than fit is cut into parts.
        let many: Vec<String> =
            ["run", "termination"].iter().map(|s| s.to_string()).chain((0..20).map(|k| format!("m{k}_1"))).collect();
        let g = column_groups(&many);
        assert_eq!(g.len(), 2);
        assert_eq!(g[1].0, "joint 1 (columns ending _1), part 2 of 2");
        assert_eq!(breakable("a_b.c<"), "a_<wbr>b.<wbr>c&lt;");
    }

    #[test]
    fn metrics_rows_per_joint() {
        let m = json!([{"scenario": "a", "controller": "pd", "termination": "completed", "duration_s": 1.0,
            "joints": [{"joint": 1, "rms_error": 0.1, "convergence_time_s": null}, {"joint": 2, "rms_error": 0.2, "convergence_time_s": 0.5}]}]);
        let h = block(&m);
        assert_eq!(h.matches("<tr><td>a</td>").count(), 2);
        assert!(h.contains("never"));
    }

    #[test]
    fn like_records_keyed_by_name_become_one_table() {
        let h = block(&json!({"rms_1": {"count": 4, "p50": 0.5}, "rms_2": {"count": 4, "p50": 0.25}}));
        assert!(h.contains("<th>name</th><th>count</th><th>p50</th>"), "{h}");
        assert!(h.contains("<td>rms_2</td>"));
    }

    #[test]
    fn nested_objects_become_dotted_columns() {
        let h = block(
            &json!([{"label": "x", "off": {"max_deg": [1.0, 2.5]}}, {"label": "y", "off": {"max_deg": [3.0, 4.0]}}]),
        );
        assert!(h.contains("<th>off.max_deg</th>"));
        assert!(h.contains("[1, 2.5]"));
    }

    #[test]
    fn poses_json_cannot_close_its_script() {
        let mut p = Page::new("t", "");
        p.poses(&Poses {
            title: "x".into(),
            t: vec![0.0],
            panels: vec![poses::Panel {
                title: "</script><b>".into(),
                bounds: [0.0, 0.0, 1.0, 1.0],
                ground: None,
                legend: true,
                arms: vec![poses::ArmTrack {
                    label: "q".into(),
                    color: "#000",
                    dashed: false,
                    frames: vec![vec![0.0, 0.0, 1.0, 1.0]],
                }],
            }],
        });
        let html = p.finish();
        assert!(!html.contains("</script><b>"));
        assert!(html.contains("\\u003c/script\\u003e"));
    }
}
