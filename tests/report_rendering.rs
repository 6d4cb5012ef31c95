//! The outputs as a person sees them: the HTML report rendered by a real headless browser
//! (Debian's `chromium`, installed by `.ci/run`) and the workbooks' charts and colour scales.
//!
//! Browser checks: no console message at all while the report loads (CSP violations, blocked
//! loads and script errors all land there), no resource fetched and no script in the report;
//! a screenshot in which every plot's region (measured in the same browser by a probe script
//! added to a copy of the report) holds drawn data, not a blank or axes-only frame. Without
//! chromium the browser tests fail when `ROBOMACH_REQUIRE_PEERS=1`, else they say they skipped.

#![allow(clippy::unwrap_used)]

use calamine::{DataType as _, Reader, Xlsx, open_workbook};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn robomach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robomach")).args(args).arg("--quiet").output().expect("the robomach binary runs")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robomach-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(args: &[&str]) -> String {
    let o = robomach(args);
    let (out, err) = (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned());
    assert!(o.status.success(), "robomach {args:?}\n{out}\n{err}");
    out
}

/// The chromium executable: `ROBOMACH_CHROMIUM`, else `chromium` / `chromium-browser` on PATH.
fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ROBOMACH_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for name in ["chromium", "chromium-browser"] {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

fn browser_or_skip(test: &str) -> Option<PathBuf> {
    match find_chromium() {
        Some(p) => Some(p),
        None if std::env::var("ROBOMACH_REQUIRE_PEERS").as_deref() == Ok("1") => {
            panic!("{test}: chromium not found and ROBOMACH_REQUIRE_PEERS=1 (apt-get install chromium)")
        }
        None => {
            eprintln!(
                "SKIPPED {test}: chromium not found (apt-get install chromium; ROBOMACH_REQUIRE_PEERS=1 makes this a failure)"
            );
            None
        }
    }
}

/// Runs headless chromium on `page` with `args`; returns (stdout, stderr). Killed after 120 s.
fn chromium(browser: &Path, profile: &Path, args: &[String], page: &Path) -> (String, String) {
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--no-first-run",
        ])
        .args(["--disable-extensions", "--disable-background-networking", "--enable-logging=stderr", "--v=0"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    let (mut so, mut se) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = so.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = se.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish on {} within 120 s", page.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (out.join().unwrap(), err.join().unwrap())
}

/// Console messages in chromium's log (`...:CONSOLE...] "message", source: ...`).
fn console_lines(stderr: &str) -> Vec<String> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).map(str::to_string).collect()
}

/// Probe appended to a copy of the report: writes every plot's page box, the page size, the
/// number of fetched resources and of other scripts into a hidden element for --dump-dom.
const PROBE: &str = "<script>(function(){var o=[];var e=document.querySelectorAll('svg.plot');\
for(var i=0;i<e.length;i++){var r=e[i].getBoundingClientRect();o.push(e[i].id+' '+Math.round(r.left+window.scrollX)+' '+\
Math.round(r.top+window.scrollY)+' '+Math.round(r.width)+' '+Math.round(r.height));}\
o.push('#page '+document.documentElement.scrollWidth+' '+document.documentElement.scrollHeight);\
o.push('#resources '+performance.getEntriesByType('resource').length);o.push('#scripts '+(document.scripts.length-1));\
var p=document.createElement('pre');p.id='robomach-probe';p.style.display='none';p.textContent=o.join('\\n');\
document.body.appendChild(p);})();</script>";

#[derive(Debug)]
struct Probe {
    boxes: Vec<(String, [u32; 4])>,
    page: (u32, u32),
    resources: u32,
    scripts: u32,
}

fn parse_probe(dom: &str) -> Probe {
    let start = dom
        .find("id=\"robomach-probe\"")
        .unwrap_or_else(|| panic!("probe output in the DOM:\n{}", &dom[dom.len().saturating_sub(2000)..]));
    let text = &dom[start..];
    let text = &text[text.find('>').unwrap() + 1..text.find("</pre>").unwrap()];
    let mut p = Probe { boxes: vec![], page: (0, 0), resources: u32::MAX, scripts: u32::MAX };
    for l in text.lines() {
        let f: Vec<&str> = l.split_whitespace().collect();
        match f[0] {
            "#page" => p.page = (f[1].parse().unwrap(), f[2].parse().unwrap()),
            "#resources" => p.resources = f[1].parse().unwrap(),
            "#scripts" => p.scripts = f[1].parse().unwrap(),
            id => p.boxes.push((
                id.to_string(),
                [f[1].parse().unwrap(), f[2].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap()],
            )),
        }
    }
    p
}

struct Image {
    width: usize,
    height: usize,
    rgba: Vec<u8>,
}

fn read_png(path: &Path) -> Image {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut d = png::Decoder::new_with_limits(file, png::Limits { bytes: 1 << 30 });
    d.set_transformations(png::Transformations::normalize_to_color8() | png::Transformations::ALPHA);
    let mut r = d.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba, "RGBA after the transformations");
    buf.truncate(info.buffer_size());
    Image { width: info.width as usize, height: info.height as usize, rgba: buf }
}

/// Pixels in a box that are clearly coloured (not white, grey or black): drawn data (series,
/// colour-mapped points, heatmap cells), as opposed to the frame, grid and text.
fn coloured_pixels(img: &Image, b: [u32; 4]) -> usize {
    let [x, y, w, h] = b.map(|v| v as usize);
    let mut n = 0;
    for j in y..(y + h).min(img.height) {
        for i in x..(x + w).min(img.width) {
            let k = 4 * (j * img.width + i);
            let (r, g, bl) = (img.rgba[k] as i32, img.rgba[k + 1] as i32, img.rgba[k + 2] as i32);
            if r.max(g).max(bl) - r.min(g).min(bl) > 40 {
                n += 1;
            }
        }
    }
    n
}

/// Renders `report` in chromium and checks it as described in the module doc; returns the
/// screenshot path.
fn check_in_browser(browser: &Path, report: &Path, expected_plots: &[&str]) -> PathBuf {
    let dir = report.parent().unwrap();
    let html = std::fs::read_to_string(report).unwrap();
    // Self-contained: no script, no external reference, no font file.
    assert!(!html.to_ascii_lowercase().contains("<script"), "no script in the report");
    for bad in ["@font-face", "@import", "src=\"http", "href=\"http", "url(http"] {
        assert!(!html.contains(bad), "no external reference ({bad})");
    }
    for p in expected_plots {
        assert!(html.contains(&format!("id=\"{p}\"")), "plot {p} in the report");
    }
    // The probe copy: the report's CSP plus our inline probe script.
    let csp_old = "default-src 'none'; style-src 'unsafe-inline'; img-src data:";
    assert!(html.contains(csp_old), "the report forbids every fetch (CSP)");
    let probe_html =
        html.replace(csp_old, &format!("{csp_old}; script-src 'unsafe-inline'")).replace("</body>", &format!("{PROBE}</body>"));
    let probe_path = dir.join("probe.html");
    std::fs::write(&probe_path, probe_html).unwrap();
    let profile = dir.join("chromium-profile");
    let (dom, log) = chromium(browser, &profile, &["--dump-dom".into(), "--window-size=1280,1000".into()], &probe_path);
    assert!(console_lines(&log).is_empty(), "console messages while loading the report:\n{}", console_lines(&log).join("\n"));
    let probe = parse_probe(&dom);
    assert_eq!(probe.resources, 0, "the report fetched nothing");
    assert_eq!(probe.scripts, 0, "the report holds no script of its own");
    for p in expected_plots {
        assert!(probe.boxes.iter().any(|(id, _)| id == p), "plot {p} laid out: {:?}", probe.boxes);
    }
    // Screenshot of the whole page (the report itself, not the copy).
    let shot = dir.join(format!("{}.png", report.file_stem().unwrap().to_string_lossy()));
    let height = probe.page.1.clamp(600, 16000);
    let (_, log) = chromium(
        browser,
        &profile,
        &[format!("--screenshot={}", shot.display()), format!("--window-size=1280,{height}")],
        report,
    );
    assert!(console_lines(&log).is_empty(), "console messages while rendering the report:\n{}", console_lines(&log).join("\n"));
    let img = read_png(&shot);
    assert_eq!((img.width, img.height), (1280, height as usize));
    for (id, b) in &probe.boxes {
        assert!(b[2] >= 300 && b[3] >= 150, "plot {id} has a usable size: {b:?}");
        assert!(b[0] + b[2] <= 1280 && b[1] + b[3] <= height, "plot {id} inside the page: {b:?}");
        let n = coloured_pixels(&img, *b);
        // A flat line (constant feed) over part of the axis is a few hundred pixels; the
        // trade-off plot is a handful of schedules (markers and a short polyline); blank is 0.
        let least = if id == "trade-off" { 60 } else { 150 };
        assert!(n >= least, "plot {id} at {b:?} shows drawn data ({n} coloured pixels)");
    }
    // The detectors can fail: a blank box has no coloured pixels, a faulty page logs.
    assert_eq!(coloured_pixels(&img, [0, height - 20, 1280, 20]), 0, "the page's bottom margin is blank");
    let bad = dir.join("faulty.html");
    std::fs::write(&bad, "<html><body><script>console.error('probe'); missingFunction();</script></body></html>").unwrap();
    let (_, log) = chromium(browser, &profile, &["--dump-dom".into()], &bad);
    assert_eq!(console_lines(&log).len(), 2, "chromium logs console errors to stderr:\n{log}");
    shot
}

const SIMULATION_PLOTS: [&str; 6] = ["map-top-0", "map-3d-0", "path-deviation", "path-force", "stiffness-0-0", "cell-sketch"];

#[test]
fn demo_report_renders_in_a_headless_browser() {
    let out = scratch("demo");
    let stdout = run_ok(&["demo", "--out", out.to_str().unwrap()]);
    let report = out.join("demo-deviation-report.html");
    assert!(stdout.contains(&report.display().to_string()), "the report is listed in the outputs:\n{stdout}");
    let Some(browser) = browser_or_skip("demo_report_renders_in_a_headless_browser") else {
        return;
    };
    let shot = check_in_browser(&browser, &report, &SIMULATION_PLOTS);
    eprintln!("screenshot: {}", shot.display());
}

/// The bracket job with a small placement search (fast in debug builds).
fn quick_optimize_job(dir: &Path) -> PathBuf {
    let sample = std::fs::read_to_string(root().join("samples/jobs/bracket.toml")).unwrap();
    let program = root().join("samples/gcode/bracket-finish.nc");
    let job = sample
        .replace("program = \"../gcode/bracket-finish.nc\"", &format!("program = {:?}", program.display().to_string()))
        .replace("coarse_steps = [3, 3, 6, 2]", "coarse_steps = [2, 2, 3, 1]")
        .replace("compensate = true", "compensate = false");
    assert!(job.contains("coarse_steps = [2, 2, 3, 1]") && job.contains("bracket-finish.nc"), "sample job as expected");
    let p = dir.join("bracket.toml");
    std::fs::write(&p, job).unwrap();
    p
}

#[test]
fn optimize_report_and_workbook_show_before_and_after() {
    let out = scratch("optimize");
    let job = quick_optimize_job(&out);
    let stdout = run_ok(&["optimize", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let report = out.join("bracket-report.html");
    assert!(stdout.contains(&report.display().to_string()), "{stdout}");
    let html = std::fs::read_to_string(&report).unwrap();
    assert!(html.contains(">initial</th>") && html.contains("improvement %"), "before/after table");
    // The workbook: before/after first, charts of the feed and deviation series, colour scale.
    let xlsx = out.join("bracket-optimize.xlsx");
    let mut wb: Xlsx<_> = open_workbook(&xlsx).unwrap();
    assert_eq!(wb.sheet_names(), vec!["Before-After", "Setups", "Feeds"]);
    let feeds = wb.worksheet_range("Feeds").unwrap();
    let n = feeds.height() - 1;
    assert!(n > 100);
    let parts = XlsxParts::read(&xlsx);
    assert_eq!(parts.charts.len(), 2, "feed and deviation charts");
    assert!(parts.charts.iter().any(|c| c.contains("Feeds!$E$2:$E$") && c.contains("Feeds!$G$2:$G$")), "feed chart series");
    assert!(parts.charts.iter().any(|c| c.contains(&format!("Feeds!$H$2:$H${}", n + 1))), "deviation chart over all rows");
    assert!(parts.sheet("Before-After").contains("<drawing "), "charts on the first sheet");
    assert!(
        parts.sheet("Feeds").contains(&format!("<conditionalFormatting sqref=\"H2:I{}\"", n + 1)),
        "colour scale on the |d| columns"
    );
    assert!(parts.sheet("Feeds").contains("<colorScale>"));
    if let Some(browser) = browser_or_skip("optimize_report_and_workbook_show_before_and_after") {
        let mut plots: Vec<String> = vec!["path-feed".into(), "cell-sketch".into(), "path-deviation".into()];
        for i in 0..html.matches("class=\"plot deviation-map\"").count() {
            plots.push(format!("map-top-{i}"));
            plots.push(format!("map-3d-{i}"));
        }
        assert!(plots.len() >= 7, "before and after maps: {plots:?}");
        let ids: Vec<&str> = plots.iter().map(String::as_str).collect();
        let shot = check_in_browser(&browser, &report, &ids);
        eprintln!("screenshot: {}", shot.display());
    }
}

/// The parts of an xlsx file the charts and formats live in.
struct XlsxParts {
    /// xl/charts/chartN.xml, in N order.
    charts: Vec<String>,
    /// (sheet name, worksheet XML).
    sheets: Vec<(String, String)>,
}

impl XlsxParts {
    fn read(path: &Path) -> Self {
        let mut z = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
        let mut read = |name: &str| -> Option<String> {
            let mut f = z.by_name(name).ok()?;
            let mut s = String::new();
            f.read_to_string(&mut s).unwrap();
            Some(s)
        };
        let charts: Vec<String> = (1..100).map_while(|i| read(&format!("xl/charts/chart{i}.xml"))).collect();
        let workbook = read("xl/workbook.xml").unwrap();
        let doc = roxmltree::Document::parse(&workbook).unwrap();
        // Sheets in workbook order are written as sheet1.xml, sheet2.xml, ... by rust_xlsxwriter.
        let names: Vec<String> =
            doc.descendants().filter(|n| n.has_tag_name("sheet")).map(|n| n.attribute("name").unwrap().to_string()).collect();
        let sheets = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), read(&format!("xl/worksheets/sheet{}.xml", i + 1)).unwrap()))
            .collect();
        XlsxParts { charts, sheets }
    }
    fn sheet(&self, name: &str) -> &str {
        &self.sheets.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("sheet {name}")).1
    }
}

#[test]
fn deviation_workbook_has_charts_and_colour_scales() {
    let out = scratch("workbook");
    run_ok(&["demo", "--out", out.to_str().unwrap()]);
    let xlsx = out.join("demo-deviation.xlsx");
    let mut wb: Xlsx<_> = open_workbook(&xlsx).unwrap();
    assert_eq!(wb.sheet_names(), vec!["Summary", "Points"], "summary first");
    let points = wb.worksheet_range("Points").unwrap();
    let n = points.height() - 1;
    let header: Vec<String> = points.rows().next().unwrap().iter().map(|c| c.to_string()).collect();
    let col = |h: &str| header.iter().position(|x| x == h).unwrap();
    let letter = |c: usize| {
        if c < 26 {
            ((b'A' + c as u8) as char).to_string()
        } else {
            format!("{}{}", (b'A' + (c / 26 - 1) as u8) as char, (b'A' + (c % 26) as u8) as char)
        }
    };
    let parts = XlsxParts::read(&xlsx);
    assert_eq!(parts.charts.len(), 4, "deviation magnitude, deviation per axis, force, SLE");
    let all = parts.charts.join("\n");
    for h in ["|d| mean [mm]", "|d| peak [mm]", "dx base mean [mm]", "dz base mean [mm]", "Fy mean [N]", "SLE [mm]"] {
        let c = letter(col(h));
        assert!(all.contains(&format!("Points!${c}$2:${c}${}", n + 1)), "a chart series over column {h} ({c})");
    }
    assert!(all.contains("<c:scatterChart>"), "scatter charts");
    assert!(parts.sheet("Summary").contains("<drawing "), "charts on the summary sheet");
    let points_xml = parts.sheet("Points");
    for h in ["dx base mean [mm]", "dz part peak [mm]", "|d| mean [mm]", "|d| peak [mm]", "SLE [mm]"] {
        let c = letter(col(h));
        assert!(points_xml.contains(&format!("<conditionalFormatting sqref=\"{c}2:{c}{}\">", n + 1)), "colour scale on {h}");
    }
    assert!(points_xml.matches("<colorScale>").count() >= 16, "one three-colour scale per deviation column");
    // Direction: a signed column's scale is centred at 0 and symmetric (the worst undercut is as
    // red-or-blue as the worst overcut, never green); magnitudes run from 0 over the tolerance.
    let rule = |h: &str| -> String {
        let c = letter(col(h));
        let start = points_xml.find(&format!("<conditionalFormatting sqref=\"{c}2:{c}{}\">", n + 1)).unwrap();
        let end = start + points_xml[start..].find("</conditionalFormatting>").unwrap();
        points_xml[start..end].to_string()
    };
    let values = |r: &str| -> Vec<f64> {
        r.split("<cfvo type=\"num\" val=\"").skip(1).map(|v| v[..v.find('"').unwrap()].parse().unwrap()).collect()
    };
    let largest =
        |h: &str| -> f64 { points.rows().skip(1).filter_map(|r| r[col(h)].get_float()).map(f64::abs).fold(0.0, f64::max) };
    for h in ["dy base mean [mm]", "SLE [mm]", "wall-normal mean [mm]"] {
        let v = values(&rule(h));
        assert_eq!(v.len(), 3, "{h}: min, 0, max numbers: {}", rule(h));
        assert!(v[1] == 0.0 && v[0] == -v[2] && v[2] > 0.0, "{h}: centred at 0: {v:?}");
        assert!((v[2] - largest(h)).abs() <= 1e-9 * v[2].max(1e-12), "{h}: spans the largest |value| {}: {v:?}", largest(h));
        assert!(rule(h).contains("FF5A8AC6") && rule(h).contains("FFFFFFFF") && rule(h).contains("FFF8696B"), "{h}");
    }
    let v = values(&rule("|d| mean [mm]"));
    assert!(v[0] == 0.0 && v[1] > 0.0 && v[2] >= 2.0 * v[1], "magnitude: 0, tolerance, max: {v:?}");
    // Charts against the path length, the deviation magnitude with the tolerance line.
    let x = letter(col("path length [mm]"));
    assert_eq!(all.matches(&format!("Points!${x}$2:${x}${}", n + 1)).count(), 9, "every series against the path length");
    assert!(all.contains("path length [mm]") && !all.contains("point index"));
    assert!(all.contains("<c:v>tolerance</c:v>") || all.contains(">tolerance<"), "the tolerance line");
    // Deterministic: a second run on the same inputs (the same folder: the workbook names the
    // job file's path) writes the same bytes.
    let first_bytes = std::fs::read(&xlsx).unwrap();
    run_ok(&["demo", "--out", out.to_str().unwrap()]);
    assert_eq!(first_bytes, std::fs::read(&xlsx).unwrap(), "same bytes");
    // Frozen header row on the points sheet.
    assert!(points_xml.contains("ySplit=\"1\"") && points_xml.contains("state=\"frozen\""));
    assert!(!points_xml.contains(&format!("sqref=\"{}2:", letter(col("q1 [deg]")))), "none on joint angles");
}

#[test]
fn stiffness_map_workbook_has_heatmap_scales_and_profile_charts() {
    let out = scratch("map");
    run_ok(&["stiffness-map", "--box-mm", "-200,200,-200,200,0,100", "--spacing-mm", "100", "--out", out.to_str().unwrap()]);
    let xlsx = out.join("stiffness-map.xlsx");
    let mut wb: Xlsx<_> = open_workbook(&xlsx).unwrap();
    assert_eq!(wb.sheet_names().len(), 2, "one sheet per z slice");
    let first = wb.sheet_names()[0].clone();
    let r = wb.worksheet_range(&first).unwrap();
    assert!(r.get_value((3, 1)).is_some(), "grid values");
    let parts = XlsxParts::read(&xlsx);
    assert_eq!(parts.charts.len(), 8, "K_x, K_y, K_z and principal K_min profiles per slice");
    // 5 x 5 grid: K_x at B4:F8, K_y at I4:M8, K_z at P4:T8.
    let s = parts.sheet(&first);
    for range in ["B4:F8", "I4:M8", "P4:T8"] {
        assert!(s.contains(&format!("<conditionalFormatting sqref=\"{range}\">")), "colour scale on {range}");
    }
}
