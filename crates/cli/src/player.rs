//! The report's interactive parts: its header line (version, date, command, machine), the
//! dynamics player (canvas and inline JavaScript over trajectories quantised to 16 bits)
//! and the sortable, filterable table. Nothing is loaded from elsewhere.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use springbench_core::animation::{self, AnimationOptions, Track};
use springbench_core::sweep::SweepRow;
use springbench_core::{AnyScene, Scene};
use springbench_render::animation::{method_color, project};

use crate::Failure;
use crate::charts::ChartOptions;
use crate::html::{base64, esc};

/// The civil date (UTC) of `secs` since 1970 (Howard Hinnant's days-from-civil inverse).
pub fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02} UTC", rem / 3600, rem % 3600 / 60)
}

/// The machine the cost columns were measured on: CPU model, cores, OS.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores available, {} {}", std::env::consts::OS, std::env::consts::ARCH)
}

/// "springbench 0.1.0, 2026-12-16 15:40 UTC, `springbench sweep …`, machine …": what the
/// wall-time columns and cost charts depend on. The one line of the report that changes
/// from run to run (with the wall times).
pub fn header_line() -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let command: Vec<String> = std::env::args()
        .enumerate()
        .map(|(i, a)| {
            if i == 0 {
                "springbench".to_string()
            } else if a.contains(' ') {
                format!("'{a}'")
            } else {
                a
            }
        })
        .collect();
    format!(
        "springbench {}, {}, command: {}, machine: {}",
        env!("CARGO_PKG_VERSION"),
        utc(now),
        command.join(" "),
        machine()
    )
}

/// Styles of the table of contents, the player and the scrolling table.
pub const CSS: &str = "#toc{background:#f8f8f8;border:1px solid #e4e4e4;padding:.4em 1em;display:inline-block}\
#toc ol{margin:.2em 0}.scroll{overflow:auto;max-height:85vh;max-width:100%}\
th{cursor:pointer}th[aria-sort=ascending]::after{content:' ▲'}th[aria-sort=descending]::after{content:' ▼'}\
#player{border:1px solid #ddd;max-width:100%}.controls{margin:.4em 0}.controls label{margin-right:1em;white-space:nowrap}";

/// Sorting (click a header) and filtering (the input above) of `table.sortable`.
pub const TABLE_JS: &str = r#"(function(){
const table=document.getElementById('sweep-table');if(!table)return;
const body=table.tBodies[0];const heads=[...table.tHead.rows[0].cells];
const key=(row,c)=>{const t=row.cells[c].textContent.trim();const v=parseFloat(t);return isNaN(v)||!/^[-+0-9.]/.test(t)?t.toLowerCase():v;};
heads.forEach((th,c)=>th.addEventListener('click',()=>{
const dir=th.getAttribute('aria-sort')==='ascending'?-1:1;
heads.forEach(h=>h.removeAttribute('aria-sort'));th.setAttribute('aria-sort',dir>0?'ascending':'descending');
const rows=[...body.rows];
rows.sort((a,b)=>{const x=key(a,c),y=key(b,c);
if(typeof x!==typeof y)return (typeof x==='number'?-1:1);
return (x<y?-1:x>y?1:0)*dir;});
rows.forEach(r=>body.appendChild(r));}));
const filter=document.getElementById('table-filter');
if(filter)filter.addEventListener('input',()=>{const words=filter.value.toLowerCase().split(/\s+/).filter(w=>w);
[...body.rows].forEach(r=>{const t=r.textContent.toLowerCase();r.style.display=words.every(w=>t.includes(w))?'':'none';});});
})();"#;

const PLAYER_JS: &str = r#"(function(){
const D=JSON.parse(document.getElementById('player-data').textContent);
const dec=b=>{const s=atob(b);const a=new Uint16Array(s.length/2);for(let i=0;i<a.length;i++)a[i]=s.charCodeAt(2*i)|(s.charCodeAt(2*i+1)<<8);return a;};
D.tracks.forEach(t=>t.pos=dec(t.q));if(D.reference)D.reference.pos=dec(D.reference.q);
const cv=document.getElementById('player'),ctx=cv.getContext('2d');
const scrub=document.getElementById('player-scrub'),play=document.getElementById('player-play'),
speed=document.getElementById('player-speed'),ghost=document.getElementById('player-ghost'),info=document.getElementById('player-time');
const F=D.frames;scrub.max=F-1;
let frame=0,playing=false,last=null,acc=0;
const W=cv.width,H=cv.height,pad=30;
const sx=(W-2*pad)/(D.hi[0]-D.lo[0]),sy=(H-2*pad)/(D.hi[1]-D.lo[1]),s=Math.min(sx,sy);
const cx=(D.lo[0]+D.hi[0])/2,cy=(D.lo[1]+D.hi[1])/2;
const px=(t,f,n)=>{const k=(f*D.nodes+n)*2;const x=D.lo[0]+t.pos[k]/65535*(D.hi[0]-D.lo[0]),y=D.lo[1]+t.pos[k+1]/65535*(D.hi[1]-D.lo[1]);
return [W/2+(x-cx)*s,H/2-(y-cy)*s];};
function rope(t,f,color,width,alpha){ctx.globalAlpha=alpha;ctx.strokeStyle=color;ctx.fillStyle=color;ctx.lineWidth=width;ctx.lineCap='round';
ctx.beginPath();for(const [i,j] of D.springs){const a=px(t,f,i),b=px(t,f,j);ctx.moveTo(a[0],a[1]);ctx.lineTo(b[0],b[1]);}ctx.stroke();
for(let n=0;n<D.nodes;n++){const p=px(t,f,n);ctx.beginPath();ctx.arc(p[0],p[1],width,0,2*Math.PI);ctx.fill();}ctx.globalAlpha=1;}
function draw(){ctx.fillStyle='#fff';ctx.fillRect(0,0,W,H);
if(ghost.checked&&D.reference)rope(D.reference,frame,'#999999',6,0.35);
D.tracks.forEach((t,i)=>{if(document.getElementById('player-m'+i).checked)rope(t,frame,t.color,2,1);
const ek=document.getElementById('player-ek'+i);const d=t.diverged_at!==null&&frame*D.frame_dt>=t.diverged_at;
ek.textContent=d?'diverged at t = '+t.diverged_at.toFixed(2)+' s':'Ek = '+t.ek[frame].toExponential(2)+' J';});
info.textContent='t = '+(frame*D.frame_dt).toFixed(2)+' s';}
function tick(ts){if(!playing)return;if(last!==null){acc+=(ts-last)/1000*parseFloat(speed.value)/D.frame_dt;const n=Math.floor(acc);
if(n>0){acc-=n;frame=(frame+n)%F;scrub.value=frame;draw();}}last=ts;requestAnimationFrame(tick);}
function setPlaying(p){playing=p;play.textContent=p?'Pause':'Play';last=null;acc=0;if(p)requestAnimationFrame(tick);}
play.addEventListener('click',()=>setPlaying(!playing));
scrub.addEventListener('input',()=>{frame=+scrub.value;draw();});
ghost.addEventListener('change',draw);D.tracks.forEach((t,i)=>document.getElementById('player-m'+i).addEventListener('change',draw));
window.springbenchPlayer={get frame(){return frame;},get playing(){return playing;},frames:F};
draw();
})();"#;

/// Positions of `track` at the player's frame times, quantised to 16 bits over [lo, hi]
/// (little-endian, base64): about 15 µm on the default rope, a tenth of a pixel.
fn quantise<const D: usize>(track: &Track<D>, times: &[f64], lo: [f64; 2], hi: [f64; 2]) -> String {
    let mut bytes = Vec::new();
    for &t in times {
        for p in track.positions_at(t) {
            let (x, y, _) = project(&p);
            for (c, v) in [x, y].into_iter().enumerate() {
                let q = if v.is_finite() {
                    ((v - lo[c]) / (hi[c] - lo[c]) * 65535.0).round().clamp(0.0, 65535.0)
                } else {
                    0.0
                };
                bytes.extend((q as u16).to_le_bytes());
            }
        }
    }
    base64(&bytes)
}

fn track_json<const D: usize>(track: &Track<D>, times: &[f64], lo: [f64; 2], hi: [f64; 2], color: [u8; 3]) -> String {
    let ek: Vec<String> = times.iter().map(|&t| format!("{:.3e}", track.kinetic_at(track.shown_time(t)))).collect();
    format!(
        "{{\"label\":\"{}\",\"color\":\"#{:02x}{:02x}{:02x}\",\"diverged_at\":{},\"ek\":[{}],\"q\":\"{}\"}}",
        esc(&track.label),
        color[0],
        color[1],
        color[2],
        track.diverged_at.map_or("null".to_string(), |t| t.to_string()),
        ek.join(","),
        quantise(track, times, lo, hi)
    )
}

fn player_for<const D: usize>(scene: &Scene<D>, rows: &[SweepRow], options: &ChartOptions) -> Result<String, Failure> {
    let methods: Vec<String> = {
        let mut m: Vec<String> = Vec::new();
        for r in rows {
            if r.method != "reference" && !m.contains(&r.method) {
                m.push(r.method.clone());
            }
        }
        m
    };
    let mut iterations = BTreeMap::new();
    for m in &methods {
        if let Some(n) = crate::charts::shown_iterations(rows, options, m) {
            iterations.insert(m.clone(), vec![n]);
        }
    }
    let panels =
        animation::panels(&methods, &iterations, None, &[options.dynamics_dt], &springbench_core::Methods::builtin())?;
    let fps = 25.0;
    let anim = AnimationOptions {
        duration: options.dynamics_seconds,
        fps,
        ghost: options.reference,
        ..AnimationOptions::default()
    };
    anim.validate()?;
    let (tracks, reference) = tracks_of(scene, rows, &panels, &anim, options)?;
    let frames = anim.frame_count() + 1;
    let times: Vec<f64> = (0..frames).map(|f| f as f64 / fps).collect();
    // One box for every track (the ones that did not diverge, and the reference).
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for t in tracks.iter().filter(|t| t.diverged_at.is_none()).chain(reference.as_ref()) {
        for p in t.frames.iter().flatten() {
            let (x, y, _) = project(p);
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
    let (lo, hi) = ([lo[0] - 0.05 * span, lo[1] - 0.05 * span], [hi[0] + 0.05 * span, hi[1] + 0.05 * span]);
    let springs: Vec<String> = scene.springs().iter().map(|s| format!("[{},{}]", s.i, s.j)).collect();
    let methods: Vec<&str> = tracks.iter().map(|t| t.method.as_str()).collect();
    let colors: Vec<[u8; 3]> =
        methods.iter().map(|m| method_color(m, &methods, &springbench_core::Methods::builtin())).collect();
    let mut data = format!(
        "{{\"frames\":{frames},\"frame_dt\":{},\"nodes\":{},\"springs\":[{}],\"lo\":[{},{}],\"hi\":[{},{}],\"tracks\":[{}]",
        1.0 / fps,
        scene.len(),
        springs.join(","),
        lo[0],
        lo[1],
        hi[0],
        hi[1],
        tracks.iter().zip(&colors).map(|(t, &c)| track_json(t, &times, lo, hi, c)).collect::<Vec<_>>().join(",")
    );
    let _ = write!(
        data,
        ",\"reference\":{}}}",
        reference.as_ref().map_or("null".to_string(), |r| track_json(r, &times, lo, hi, [150, 150, 150]))
    );
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<h2 id=\"dynamics\">Dynamics</h2>\n<p class=\"small\">The dynamics runs (k = {} N/m, dt = {} s, {} s, the sweep's middle \
         iteration counts) drawn over the reference motion (grey). Tick the methods to show; the scrubber moves through time.</p>",
        options.dynamics_stiffness, options.dynamics_dt, options.dynamics_seconds
    );
    let _ = writeln!(
        s,
        "<div class=\"controls\"><button id=\"player-play\" type=\"button\">Play</button> \
         <input id=\"player-scrub\" type=\"range\" min=\"0\" max=\"{}\" value=\"0\" step=\"1\" style=\"width:50%\"> \
         <span id=\"player-time\">t = 0.00 s</span> \
         <label>speed <select id=\"player-speed\"><option value=\"0.25\">0.25×</option><option value=\"0.5\">0.5×</option>\
         <option value=\"1\" selected>1×</option><option value=\"2\">2×</option></select></label> \
         <label><input id=\"player-ghost\" type=\"checkbox\" checked> reference</label></div>",
        frames - 1
    );
    let _ = writeln!(s, "<div class=\"controls\">");
    for (i, (t, c)) in tracks.iter().zip(&colors).enumerate() {
        let _ = writeln!(
            s,
            "<label style=\"color:#{:02x}{:02x}{:02x}\"><input id=\"player-m{i}\" type=\"checkbox\" checked> {} \
             <span class=\"small\" id=\"player-ek{i}\"></span></label>",
            c[0],
            c[1],
            c[2],
            esc(&t.label)
        );
    }
    let _ = writeln!(s, "</div>\n<canvas id=\"player\" width=\"960\" height=\"400\"></canvas>");
    // `</` cannot occur in the data (numbers, base64, escaped labels), so it cannot end
    // the script element early.
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"player-data\">{data}</script>\n<script>{PLAYER_JS}</script>"
    );
    Ok(s)
}

/// A row's recorded motion as a player track (`None` without recorded positions or of
/// another dimension).
fn recorded_track<const D: usize>(
    label: String,
    method: &str,
    t: &springbench_core::recording::Trace,
) -> Option<Track<D>> {
    if t.frames.is_empty() || t.dimension != D {
        return None;
    }
    Some(Track {
        label,
        method: method.to_string(),
        frame_time: t.frame_time_s.clone(),
        frames: t.frames_as::<D>(),
        energy_time: t.time_s.clone(),
        kinetic: t.kinetic_j.clone(),
        diverged_at: t.diverged_at_s,
    })
}

/// The player's tracks: each panel's from its row's recorded positions, and the
/// reference ghost from the context's recorded trajectory; only those not recorded (a
/// table read back from disk) are run now.
#[allow(clippy::type_complexity)]
fn tracks_of<const D: usize>(
    scene: &Scene<D>,
    rows: &[SweepRow],
    panels: &[animation::PanelSpec],
    anim: &AnimationOptions,
    options: &ChartOptions,
) -> Result<(Vec<Track<D>>, Option<Track<D>>), Failure> {
    use crate::charts::dynamics::{recorded_motion, recorded_reference};
    let (k, dt) = (options.dynamics_stiffness, options.dynamics_dt);
    let recorded: Vec<Option<Track<D>>> = panels
        .iter()
        .map(|p| {
            let n = match p.options.get("iterations") {
                Some(springbench_core::OptionValue::Int(n)) => usize::try_from(*n).ok(),
                _ => None,
            };
            let label = match n {
                Some(n) => format!("{} {n} it", p.method),
                None => p.method.clone(),
            };
            recorded_motion(rows, &p.method, n, k, dt).and_then(|t| recorded_track(label, &p.method, t))
        })
        .collect();
    let ghost = if anim.ghost {
        recorded_reference(rows, k, dt).and_then(|t| recorded_track("reference".into(), "reference", t))
    } else {
        None
    };
    let missing: Vec<animation::PanelSpec> =
        panels.iter().zip(&recorded).filter(|(_, r)| r.is_none()).map(|(p, _)| p.clone()).collect();
    let need_ghost = anim.ghost && ghost.is_none();
    let (mut made, made_ghost) = if missing.is_empty() && !need_ghost {
        (Vec::new(), None)
    } else if missing.is_empty() {
        // Only the ghost: a reference panel alone, its run being the ghost.
        let spec = animation::PanelSpec {
            method: "reference".into(),
            options: springbench_core::MethodOptions::new(),
            time_step: panels.iter().map(|p| p.time_step).fold(f64::INFINITY, f64::min).min(0.01),
        };
        let (mut t, _) = animation::tracks(
            scene,
            &[spec],
            &AnimationOptions { ghost: false, ..anim.clone() },
            &springbench_core::Methods::builtin(),
        )?;
        (Vec::new(), t.pop())
    } else {
        animation::tracks(
            scene,
            &missing,
            &AnimationOptions { ghost: need_ghost, ..anim.clone() },
            &springbench_core::Methods::builtin(),
        )?
    };
    made.reverse();
    let tracks = recorded.into_iter().map(|r| r.or_else(|| made.pop()).expect("one made per missing panel")).collect();
    Ok((tracks, ghost.or(made_ghost)))
}

/// The player's section of report.html for the dynamics runs of `options`.
pub fn player(rows: &[SweepRow], options: &ChartOptions) -> Result<String, Failure> {
    match crate::charts::dynamics::scene_at(rows, options, options.dynamics_stiffness)? {
        AnyScene::Planar(s) => player_for(&s, rows, options),
        AnyScene::Spatial(s) => player_for(&s, rows, options),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_dates() {
        assert_eq!(super::utc(0), "1970-01-01 00:00 UTC");
        assert_eq!(super::utc(951_782_400), "2000-02-29 00:00 UTC");
        assert_eq!(super::utc(1_797_431_100), "2026-12-16 14:25 UTC");
    }
}
