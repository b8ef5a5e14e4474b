// Open SVG plots in headless Chromium (the Chromium and puppeteer-core the viewer check uses,
// ../shared/viewer) and check their layout with the browser's own text metrics (getBBox):
//   - every text element lies inside the SVG's viewBox;
//   - every legend box (<rect data-fluttersim="legend">, written by src/plot) lies inside its
//     column (<rect data-fluttersim="legend-area">) and every text that starts in it ends in it;
//     an SVG without these marks (an older plot) has its legend frames found as plotters draws
//     them (a black-bordered rect with texts in it), each of which must lie inside the viewBox,
//     hold its texts and overlap no other legend;
//   - the drawing fills its canvas (the union of all drawn elements covers 90 % of its width and
//     of its height).
// Prints one line per plot and per problem; exits 1 when any plot has a problem.
//
//   node check_plots.js [--png=DIR] [--scale=S] FILE.svg...
"use strict";
const puppeteer = require("puppeteer-core");
const fs = require("fs"), path = require("path");

const args = process.argv.slice(2);
const opt = Object.fromEntries(args.filter((a) => a.startsWith("--")).map((a) => a.slice(2).split("=")));
const files = args.filter((a) => !a.startsWith("--"));
const pngDir = opt.png;
const scale = Number(opt.scale || 1);
// A text may touch a box's edge: anti-aliasing and rounding of getBBox (px).
const SLACK = 1.0;
const FILL = 0.9;

function check(SLACK) {
  const svg = document.querySelector("svg");
  const vb = svg.viewBox.baseVal && svg.viewBox.baseVal.width
    ? svg.viewBox.baseVal
    : { x: 0, y: 0, width: svg.width.baseVal.value, height: svg.height.baseVal.value };
  const box = (el) => {
    // The element's box in the root's user space (a rotated axis label included).
    const b = el.getBBox(), m = el.getCTM(), r = svg.getCTM().inverse().multiply(m);
    const pts = [[b.x, b.y], [b.x + b.width, b.y], [b.x, b.y + b.height], [b.x + b.width, b.y + b.height]]
      .map(([x, y]) => { const p = svg.createSVGPoint(); p.x = x; p.y = y; return p.matrixTransform(r); });
    const xs = pts.map((p) => p.x), ys = pts.map((p) => p.y);
    return { x0: Math.min(...xs), y0: Math.min(...ys), x1: Math.max(...xs), y1: Math.max(...ys) };
  };
  const inside = (a, b, s) => a.x0 >= b.x0 - s && a.y0 >= b.y0 - s && a.x1 <= b.x1 + s && a.y1 <= b.y1 + s;
  const fmt = (b) => `[${b.x0.toFixed(1)}, ${b.y0.toFixed(1)}]–[${b.x1.toFixed(1)}, ${b.y1.toFixed(1)}]`;
  const view = { x0: vb.x, y0: vb.y, x1: vb.x + vb.width, y1: vb.y + vb.height };
  const problems = [];
  const texts = [...svg.querySelectorAll("text")].filter((t) => t.textContent.trim() !== "")
    .map((t) => ({ text: t.textContent.trim(), b: box(t) }));
  for (const t of texts) {
    if (!inside(t.b, view, SLACK)) problems.push(`text "${t.text.slice(0, 60)}" ${fmt(t.b)} outside the viewBox ${fmt(view)}`);
  }
  const rect = (r) => box(r);
  let legends = [...svg.querySelectorAll('rect[data-fluttersim="legend"]')].map(rect);
  const areas = [...svg.querySelectorAll('rect[data-fluttersim="legend-area"]')].map(rect);
  const marked = legends.length + areas.length > 0;
  if (!marked) {
    // plotters' own legends: a frame with a black border and texts inside.
    legends = [...svg.querySelectorAll('rect[stroke="#000000"][fill="none"]')].map(rect)
      .filter((l) => texts.some((t) => t.b.x0 >= l.x0 && t.b.x0 <= l.x1 && t.b.y0 >= l.y0 && t.b.y0 <= l.y1));
  }
  legends.forEach((l, i) => {
    if (marked) {
      const home = areas.find((a) => (l.x0 + l.x1) / 2 >= a.x0 && (l.x0 + l.x1) / 2 <= a.x1 && (l.y0 + l.y1) / 2 >= a.y0 && (l.y0 + l.y1) / 2 <= a.y1);
      if (!home) problems.push(`legend ${fmt(l)} in no legend column`);
      else if (!inside(l, home, SLACK)) problems.push(`legend ${fmt(l)} larger than its column ${fmt(home)}`);
    }
    if (!inside(l, view, SLACK)) problems.push(`legend ${fmt(l)} outside the viewBox ${fmt(view)}`);
    legends.forEach((m, j) => {
      if (j > i && l.x0 < m.x1 && m.x0 < l.x1 && l.y0 < m.y1 && m.y0 < l.y1) problems.push(`legends ${fmt(l)} and ${fmt(m)} overlap`);
    });
    for (const t of texts) {
      const starts = t.b.x0 >= l.x0 && t.b.x0 <= l.x1 && (t.b.y0 + t.b.y1) / 2 >= l.y0 && (t.b.y0 + t.b.y1) / 2 <= l.y1;
      if (starts && !inside(t.b, l, SLACK)) problems.push(`legend text "${t.text.slice(0, 60)}" ${fmt(t.b)} leaves its box ${fmt(l)}`);
    }
  });
  // Everything drawn but the background.
  const drawn = [...svg.querySelectorAll("polyline, line, path, circle, polygon, text, rect")]
    .filter((e) => !e.hasAttribute("data-fluttersim"))
    .filter((e) => !(e.tagName === "rect" && Math.abs(e.width.baseVal.value - vb.width) < 1 && Math.abs(e.height.baseVal.value - vb.height) < 1))
    .map(box).filter((b) => b.x1 > b.x0 || b.y1 > b.y0);
  const u = drawn.reduce((a, b) => ({ x0: Math.min(a.x0, b.x0), y0: Math.min(a.y0, b.y0), x1: Math.max(a.x1, b.x1), y1: Math.max(a.y1, b.y1) }),
    { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity });
  const fw = (Math.min(u.x1, view.x1) - Math.max(u.x0, view.x0)) / vb.width;
  const fh = (Math.min(u.y1, view.y1) - Math.max(u.y0, view.y0)) / vb.height;
  return { problems, size: [vb.width, vb.height], texts: texts.length, legends: legends.length, marked, fill: [fw, fh] };
}

(async () => {
  const browser = await puppeteer.launch({
    executablePath: opt.chromium || "/usr/bin/chromium", headless: true,
    args: ["--no-sandbox", "--lang=en-US", "--allow-file-access-from-files"],
  });
  let failed = 0;
  try {
    const page = await browser.newPage();
    for (const f of files) {
      const abs = path.resolve(f);
      const head = fs.readFileSync(abs, "utf8").slice(0, 400);
      const m = /width="(\d+)" height="(\d+)"/.exec(head);
      const [w, h] = m ? [Number(m[1]), Number(m[2])] : [1200, 900];
      await page.setViewport({ width: w, height: h, deviceScaleFactor: scale });
      await page.goto("file://" + abs, { waitUntil: "load" });
      const r = await page.evaluate(check, SLACK);
      if (r.fill[0] < FILL || r.fill[1] < FILL) {
        r.problems.push(`the drawing covers ${(100 * r.fill[0]).toFixed(0)} % × ${(100 * r.fill[1]).toFixed(0)} % of the canvas (at least ${100 * FILL} % expected)`);
      }
      const verdict = r.problems.length ? "FAIL" : "ok";
      console.log(`${verdict} ${f}: ${r.size[0]}x${r.size[1]}, ${r.texts} texts, ${r.legends} legends${r.marked ? "" : " (unmarked: plotters' own)"}, fills ${(100 * r.fill[0]).toFixed(0)} % x ${(100 * r.fill[1]).toFixed(0)} %`);
      for (const p of r.problems.slice(0, 12)) console.log(`    ${p}`);
      if (r.problems.length > 12) console.log(`    ... and ${r.problems.length - 12} more`);
      if (r.problems.length) failed++;
      if (pngDir) {
        fs.mkdirSync(pngDir, { recursive: true });
        await page.screenshot({ path: path.join(pngDir, path.basename(f, ".svg") + ".png"), fullPage: true });
      }
    }
  } finally {
    await browser.close();
  }
  process.exit(failed ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(2); });
