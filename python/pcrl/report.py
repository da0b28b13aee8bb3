"""``pcrl report RUN``: one self-contained HTML page about a run, readable offline.

The page (``RUN/report.html``) holds everything inline, with no network access: the summary of
``pcrl eval``; an interactive view of the reached values against the Pareto front (any two
objectives, hover for a preference's value, click to choose it); a preference control (one slider
per objective, normalized to a preference p) that shows the value the agent reaches for the
nearest test preference, read from eval.json; the figures of ``pcrl plot`` (PNG, base64); the
metrics table with what each metric means, the paper's numbers; and the config. Its JavaScript is
pcrl's own (``_SCRIPT`` below), plain DOM and SVG, no library.

Opening the page with ``#selftest`` appended to its address runs a check inside the page: it moves
the preference sliders, confirms the shown value changes, and writes the outcome (and any
JavaScript error) as JSON into the element ``#selftest-result``, which a headless browser's
``--dump-dom`` prints (tests/python/test_report.py).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pcrl import io as pio

#: The report's file name in the run directory.
REPORT_FILE = "report.html"

#: Figures the page shows, in order, with a caption each (a missing one is left out).
FIGURES = (
    (
        "values_3d.png",
        "Reached values against the Pareto front, first three objectives, with a few preferences' "
        "rays and where the agent landed for each.",
    ),
    (
        "values_pairs.png",
        "Every pair of objectives: the front, all reached values, and the rays of the test "
        "preferences that weight only that pair, coloured by weight, with their values.",
    ),
    (
        "controllability.png",
        "Controllability: for each test preference, the cosine between p and the value reached for it.",
    ),
    ("training.png", "Training curves against env steps."),
    ("selection.png", "Best-agent selection: test-grid HV and CS of every selection evaluation."),
    ("tip_heatmaps.png", "Fingertip coverage for the profile's preferences (Fig. 6b)."),
)

#: What each eval.json metric means, for the metrics table.
METRIC_MEANINGS = {
    "eval/hypervolume": "HV: volume of objective space the reached values dominate, from the reference point "
    "(higher is better)",
    "eval/best_hypervolume": "the best HV any greedy policy can reach (Fruit-Tree: all non-dominated leaves)",
    "eval/hv_fraction": "HV / best reachable HV",
    "eval/cosine_similarity": "CS: mean over the test preferences of cos(p, v(p)); 1 = every value on its "
    "preference's ray",
    "eval/distinct_values": "number of different value vectors reached (an agent that ignores p reaches 1)",
    "eval/num_preferences": "test preferences on the grid",
    "eval/episodes_per_preference": "episodes per test preference (their mean return is v(p))",
    "eval/stochastic": "whether actions were sampled (else the mode of the policy)",
    "eval/onr": "share of this run's values non-dominated among several runs' values (eq. 22)",
}


def _figures_current(run_dir: Path, out: Path, names: list[str]) -> bool:
    """Whether every figure exists and is newer than eval.json and metrics.jsonl."""
    inputs = [run_dir / pio.EVAL_JSON, run_dir / pio.METRICS_FILE]
    newest = max(path.stat().st_mtime for path in inputs if path.exists())
    return all((out / name).exists() and (out / name).stat().st_mtime >= newest for name in names)


def _expected_figures(config: Any, run_dir: Path, m: int) -> list[str]:
    """The figures plot_run draws for this run."""
    names = (["values_3d.png"] if m >= 3 else []) + ["values_pairs.png", "controllability.png", "training.png"]
    if (run_dir / pio.BEST_JSON).exists():
        names.append("selection.png")
    if config.profile.heatmap_prefs:
        names.append("tip_heatmaps.png")
    return names


def _rounded(array: np.ndarray, digits: int = 6) -> list[Any]:
    """An array as nested lists of floats with ``digits`` significant digits (a smaller page)."""
    return [[float(f"{x:.{digits}g}") for x in row] for row in np.asarray(array, dtype=np.float64)]


def _flat_config(data: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """The config's fields as (name, value) rows, the algorithm's under ``algo.``."""
    rows: list[tuple[str, Any]] = []
    for key in sorted(data):
        value = data[key]
        if isinstance(value, dict):
            rows += _flat_config(value, f"{prefix}{key}.")
        else:
            rows.append((prefix + key, value))
    return rows


def report_data(run_dir: str | Path) -> dict[str, Any]:
    """Everything the page's script reads: preferences, values, cosines, the front, names and metrics."""
    from pcrl.loading import read_config
    from pcrl.plots import cosines, pareto_front

    run_dir = Path(run_dir)
    config = read_config(run_dir)
    payload = pio.read_json(run_dir / pio.EVAL_JSON)
    prefs = np.asarray(payload["prefs"], dtype=np.float64)
    values = np.asarray(payload["values"], dtype=np.float64)
    front, front_label = pareto_front(config, values)
    return {
        "run": config.default_run_name(),
        "names": config.profile.objective_names(config.reward_dim),
        "prefs": _rounded(prefs),
        "values": _rounded(values),
        "cos": [float(f"{x:.6g}") for x in cosines(prefs, values)],
        "front": _rounded(front),
        "front_label": front_label,
        "reference": [float(x) for x in config.profile.reference_point(config)],
        "metrics": {k: v for k, v in payload.items() if k.startswith("eval/")},
    }


def _metrics_rows(metrics: dict[str, Any]) -> str:
    """The metrics table's rows (HTML)."""
    rows = []
    for key in sorted(metrics):
        value = metrics[key]
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        rows.append(
            f"<tr><td><code>{html.escape(key)}</code></td><td class=num>{html.escape(text)}</td>"
            f"<td>{html.escape(METRIC_MEANINGS.get(key, ''))}</td></tr>"
        )
    return "\n".join(rows)


def _paper_html(config: Any) -> str:
    """The paper's result for the run's setting, or a sentence saying there is none."""
    from pcrl.paper import paper_difference, paper_note, paper_result_for

    found = paper_result_for(config)
    other = paper_difference(config)
    if other is not None:
        return (
            f"<p>The paper's result for this setting is not comparable with this run: it was {html.escape(other)}.</p>"
        )
    if found is None:
        return "<p>The paper reports no result for this env, number of objectives and method.</p>"
    cells = []
    for key, label in (("hypervolume", "HV"), ("cosine_similarity", "CS")):
        if key in found:
            std = f" ± {found[key + '_std']:.4g}" if key + "_std" in found else ""
            cells.append(f"{label} {found[key]:.4g}{std}")
    note = paper_note(config.env) or ""
    return (
        f"<p>Paper, {html.escape(found['source'])} ({html.escape(config.method)}, {config.reward_dim} "
        f"objectives; mean ± std over 5 seeds' best agents): <b>{html.escape(', '.join(cells))}</b>. "
        f"{html.escape(note)}</p>"
    )


def render_report(run_dir: str | Path, figures_dir: str | Path | None = None) -> str:
    """The report page of a run as one HTML string (figures read from ``figures_dir``, default RUN/figures)."""
    from pcrl.loading import read_config
    from pcrl.summary import best_agent_line, summary_text

    run_dir = Path(run_dir)
    config = read_config(run_dir)
    figures = Path(figures_dir) if figures_dir else run_dir / pio.FIGURES_DIR
    data = report_data(run_dir)
    metrics = data["metrics"]
    summary = summary_text(config, metrics)
    best_path = run_dir / pio.BEST_JSON
    if best_path.exists():
        summary += "\n" + best_agent_line(pio.read_json(best_path))
    # The figures, inlined as base64 PNG.
    blocks = []
    for name, caption in FIGURES:
        path = figures / name
        if path.exists():
            encoded = base64.b64encode(path.read_bytes()).decode("ascii")
            blocks.append(
                f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{encoded}">'
                f"<figcaption>{html.escape(name)}: {html.escape(caption)}</figcaption></figure>"
            )
    config_rows = "\n".join(
        f"<tr><td><code>{html.escape(k)}</code></td><td>{html.escape(json.dumps(v))}</td></tr>"
        for k, v in _flat_config(config.to_dict())
    )
    best_table = ""
    if best_path.exists():
        best = pio.read_json(best_path)
        best_table = (
            f"<h3>The best agent (round {best['round']}, {best['steps']} env steps, kept by "
            f"{html.escape(str(best['metric']))}; best.pt)</h3>"
            f"<table><tr><th>metric</th><th>value</th><th>meaning</th></tr>"
            f"{_metrics_rows(best['metrics'])}</table>"
        )
    # JSON inside <script>: "</" would end the element early.
    data_json = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    step = config.eval_resolution
    return _PAGE.format(
        title=html.escape(f"pcrl report: {data['run']}"),
        run=html.escape(data["run"]),
        run_dir=html.escape(str(run_dir)),
        summary=html.escape(summary),
        k=len(data["prefs"]),
        step=f"{step:g}",
        figures="\n".join(blocks) or "<p>No figures (run <code>pcrl plot RUN</code>).</p>",
        metrics=_metrics_rows(metrics),
        best=best_table,
        paper=_paper_html(config),
        config=config_rows,
        data=data_json,
        script=_SCRIPT,
    )


def write_report(
    run_dir: str | Path, out: str | Path | None = None, *, progress: Callable[[str], None] | None = None
) -> Path:
    """Writes the run's report page (default RUN/report.html) and returns its path.

    Evaluates the run first when it has no eval.json, and draws the figures when they are missing
    or older than eval.json / metrics.jsonl (``pcrl.plots.plot_run``, into RUN/figures).
    ``progress`` is called with the name of each step before it runs.
    """
    from pcrl.loading import read_config
    from pcrl.plots import plot_run

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run: {str(run_dir)!r} does not exist")
    config = read_config(run_dir)
    figures = run_dir / pio.FIGURES_DIR
    m = config.reward_dim
    if not (run_dir / pio.EVAL_JSON).exists() or not _figures_current(
        run_dir, figures, _expected_figures(config, run_dir, m)
    ):
        plot_run(run_dir, progress=progress)
    if progress:
        progress(REPORT_FILE)
    path = Path(out) if out else run_dir / REPORT_FILE
    pio.atomic_write_text(path, render_report(run_dir, figures))
    return path


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<script>
// Errors of the page's own script, kept for the self-test (#selftest) and shown in the page.
window.pcrlErrors = [];
window.addEventListener("error", function (e) {{ window.pcrlErrors.push(String(e.message || e)); }});
</script>
<style>
body {{ font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1180px;
       padding: 0 18px 40px; color: #1d2327; line-height: 1.45; }}
h1 {{ font-size: 1.5em; margin-bottom: 0.2em; }}
h2 {{ font-size: 1.2em; margin-top: 1.8em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }}
h3 {{ font-size: 1.05em; }}
pre.summary {{ background: #f6f7f9; padding: 10px 12px; border-radius: 6px; overflow-x: auto; font-size: 0.85em; }}
table {{ border-collapse: collapse; font-size: 0.9em; }}
td, th {{ border-bottom: 1px solid #e4e4e4; padding: 3px 10px 3px 0; text-align: left; vertical-align: top; }}
td.num {{ font-variant-numeric: tabular-nums; white-space: nowrap; }}
figure {{ margin: 1.2em 0; }}
figure img {{ max-width: 100%; border: 1px solid #eee; }}
figcaption {{ font-size: 0.85em; color: #555; }}
.row {{ display: flex; flex-wrap: wrap; gap: 24px; align-items: flex-start; }}
.panel {{ flex: 1 1 520px; min-width: 320px; }}
.sliders label {{ display: grid; grid-template-columns: 170px 1fr 54px; gap: 8px; align-items: center;
                  font-size: 0.9em; }}
.sliders input[type=range] {{ width: 100%; }}
#shown {{ background: #f6f7f9; padding: 8px 10px; border-radius: 6px; font-size: 0.9em; }}
#shown table td {{ border: none; padding: 1px 10px 1px 0; }}
.note {{ font-size: 0.85em; color: #555; }}
#tooltip {{ position: fixed; pointer-events: none; background: rgba(255,255,255,0.95); border: 1px solid #999;
           padding: 4px 6px; font-size: 0.8em; display: none; border-radius: 4px; }}
svg text {{ font-size: 11px; fill: #333; }}
.errors {{ color: #b00020; }}
</style>
</head>
<body>
<h1>pcrl report: {run}</h1>
<p class="note">Run directory <code>{run_dir}</code>. This page is self-contained: it needs no network and
holds its data, figures and script inline.</p>
<pre id="selftest-result" hidden></pre>
<div id="errors" class="errors"></div>

<h2>Summary</h2>
<pre class="summary">{summary}</pre>

<h2>Choose a preference</h2>
<div class="row">
<div class="panel">
<div class="sliders" id="sliders"></div>
<p class="note">The sliders set relative weights; p is their normalized vector. The value shown is the one the
agent reached in the final evaluation (eval.json) for the <b>nearest of the {k} test preferences</b> (grid step
{step}); pcrl measured no other preference. The agent itself takes any p:
<code>pcrl.load(RUN).act(obs, p)</code>.</p>
</div>
<div class="panel"><div id="shown"></div><svg id="bars" width="520" height="190"></svg></div>
</div>

<h2>Reached values against the front</h2>
<p>x: <select id="xaxis"></select> y: <select id="yaxis"></select>
<span class="note">Hover a point for its preference and value; click a reached value to choose its
preference.</span></p>
<svg id="front" width="720" height="520" role="img" aria-label="reached values against the front"></svg>
<div id="tooltip"></div>

<h2>Figures</h2>
{figures}

<h2>Metrics (eval.json)</h2>
<table><tr><th>metric</th><th>value</th><th>meaning</th></tr>
{metrics}
</table>
{best}
<h3>The paper's numbers for this setting</h3>
{paper}

<h2>Config (config.json)</h2>
<table><tr><th>setting</th><th>value</th></tr>
{config}
</table>

<script type="application/json" id="pcrl-data">{data}</script>
<script>
{script}
</script>
<script>
// After the page's script: show its errors, and hand them to a self-test that could not run.
(function () {{
  var errors = window.pcrlErrors, node = document.getElementById("selftest-result");
  if (errors.length) {{ document.getElementById("errors").textContent = "Script errors: " + errors.join("; "); }}
  if (window.location.hash === "#selftest" && node.hidden) {{
    node.textContent = JSON.stringify({{ok: false, errors: errors, steps: []}});
    node.hidden = false;
  }}
}})();
</script>
</body>
</html>
"""


#: The page's script: sliders -> nearest test preference -> its value; the SVG front; the self-test.
_SCRIPT = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("pcrl-data").textContent);
  var m = data.names.length;
  var SVG = "http://www.w3.org/2000/svg";
  var chosen = 0;

  // Small helpers: number formatting, SVG elements, vectors.
  function fmt(x) {
    var a = Math.abs(x);
    if (a !== 0 && (a >= 1e6 || a < 1e-3)) { return x.toExponential(3); }
    return String(Number(x.toPrecision(4)));
  }
  function vec(v) { return "[" + v.map(fmt).join(", ") + "]"; }
  function el(name, attrs, parent) {
    var node = document.createElementNS(SVG, name);
    for (var key in attrs) { node.setAttribute(key, attrs[key]); }
    if (parent) { parent.appendChild(node); }
    return node;
  }
  function clear(node) { while (node.firstChild) { node.removeChild(node.firstChild); } }
  function column(rows, i) { return rows.map(function (r) { return r[i]; }); }
  function niceTicks(lo, hi, count) {
    var span = hi - lo || 1, step = Math.pow(10, Math.floor(Math.log10(span / count)));
    var err = span / count / step;
    step *= err >= 7.5 ? 10 : err >= 3.5 ? 5 : err >= 1.5 ? 2 : 1;
    var ticks = [];
    for (var t = Math.ceil(lo / step) * step; t <= hi + 1e-9 * span; t += step) { ticks.push(t); }
    return ticks;
  }

  // The test preference nearest to a weight vector (normalized to the simplex).
  function normalize(w) {
    var s = w.reduce(function (a, b) { return a + b; }, 0);
    return s > 0 ? w.map(function (x) { return x / s; }) : w.map(function () { return 1 / m; });
  }
  function nearest(p) {
    var best = 0, bestD = Infinity;
    for (var k = 0; k < data.prefs.length; k++) {
      var d = 0;
      for (var i = 0; i < m; i++) { var e = data.prefs[k][i] - p[i]; d += e * e; }
      if (d < bestD) { bestD = d; best = k; }
    }
    return best;
  }

  // One slider per objective.
  var box = document.getElementById("sliders");
  var sliders = [], outputs = [];
  data.names.forEach(function (name, i) {
    var label = document.createElement("label");
    var text = document.createElement("span");
    text.textContent = name;
    var input = document.createElement("input");
    input.type = "range"; input.min = "0"; input.max = "100"; input.step = "1"; input.value = "50";
    input.setAttribute("aria-label", "weight of " + name);
    var out = document.createElement("span");
    label.appendChild(text); label.appendChild(input); label.appendChild(out);
    box.appendChild(label);
    input.addEventListener("input", update);
    sliders.push(input); outputs.push(out);
  });
  function weights() { return sliders.map(function (s) { return Number(s.value); }); }
  function setWeights(w) { sliders.forEach(function (s, i) { s.value = String(Math.round(w[i])); }); update(); }

  // The chosen preference's value, as text and as bars against the front's range.
  var hi = [], lo = [];
  for (var i = 0; i < m; i++) {
    var all = column(data.front, i).concat(column(data.values, i));
    hi.push(Math.max.apply(null, all)); lo.push(Math.min.apply(null, all.concat([0])));
  }
  function showChosen(p) {
    var v = data.values[chosen], q = data.prefs[chosen];
    var shown = document.getElementById("shown");
    shown.innerHTML = "";
    var table = document.createElement("table");
    [["your p (normalized)", vec(p)], ["nearest test preference p", vec(q)],
     ["value reached v(p)", vec(v)], ["cos(p, v(p))", fmt(data.cos[chosen])]].forEach(function (row, r) {
      var tr = document.createElement("tr");
      var a = document.createElement("td"); a.textContent = row[0];
      var b = document.createElement("td"); b.textContent = row[1];
      if (r === 2) { b.id = "shown-value"; b.style.fontWeight = "bold"; }
      if (r === 1) { b.id = "shown-pref"; }
      tr.appendChild(a); tr.appendChild(b); table.appendChild(tr);
    });
    shown.appendChild(table);
    var svg = document.getElementById("bars");
    clear(svg);
    var W = 520, rowH = Math.min(28, 170 / m), left = 170, width = W - left - 70;
    v.forEach(function (x, j) {
      var y = 8 + j * rowH, span = (hi[j] - lo[j]) || 1;
      el("text", {x: 0, y: y + rowH * 0.6}, svg).textContent = data.names[j];
      el("rect", {x: left, y: y + 2, width: width, height: rowH - 6, fill: "#eef1f5"}, svg);
      el("rect", {x: left, y: y + 2, width: Math.max(0, (x - lo[j]) / span * width), height: rowH - 6,
                  fill: "#d62728"}, svg);
      el("text", {x: left + width + 6, y: y + rowH * 0.6}, svg).textContent = fmt(x);
    });
    el("text", {x: 0, y: 8 + m * rowH + 12}, svg).textContent =
      "bars: v(p) per objective, scaled to the range of the front and of all reached values";
  }
  function update() {
    var w = weights(), p = normalize(w);
    outputs.forEach(function (o, i) { o.textContent = p[i].toFixed(2); });
    chosen = nearest(p);
    showChosen(p);
    drawFront();
  }

  // The front view: axes choice, front, reached values, the chosen preference's ray and value.
  var xs = document.getElementById("xaxis"), ys = document.getElementById("yaxis");
  data.names.forEach(function (name, i) {
    [xs, ys].forEach(function (sel) {
      var o = document.createElement("option"); o.value = String(i); o.textContent = name; sel.appendChild(o);
    });
  });
  ys.value = String(Math.min(1, m - 1));
  xs.addEventListener("change", drawFront); ys.addEventListener("change", drawFront);
  var tip = document.getElementById("tooltip");
  function drawFront() {
    var svg = document.getElementById("front"), W = 720, H = 520, L = 60, R = 200, T = 16, B = 44;
    clear(svg);
    var xi = Number(xs.value), yi = Number(ys.value);
    var px = column(data.front, xi).concat(column(data.values, xi), [0]);
    var py = column(data.front, yi).concat(column(data.values, yi), [0]);
    var x0 = Math.min.apply(null, px), x1 = Math.max.apply(null, px);
    var y0 = Math.min.apply(null, py), y1 = Math.max.apply(null, py);
    var padX = (x1 - x0) * 0.05 || 1, padY = (y1 - y0) * 0.05 || 1;
    x0 -= padX; x1 += padX; y0 -= padY; y1 += padY;
    function sx(x) { return L + (x - x0) / (x1 - x0) * (W - L - R); }
    function sy(y) { return H - B - (y - y0) / (y1 - y0) * (H - T - B); }
    // Axes and ticks.
    el("rect", {x: L, y: T, width: W - L - R, height: H - T - B, fill: "none", stroke: "#999"}, svg);
    niceTicks(x0, x1, 6).forEach(function (t) {
      el("line", {x1: sx(t), x2: sx(t), y1: T, y2: H - B, stroke: "#eee"}, svg);
      el("text", {x: sx(t), y: H - B + 14, "text-anchor": "middle"}, svg).textContent = fmt(t);
    });
    niceTicks(y0, y1, 6).forEach(function (t) {
      el("line", {x1: L, x2: W - R, y1: sy(t), y2: sy(t), stroke: "#eee"}, svg);
      el("text", {x: L - 6, y: sy(t) + 4, "text-anchor": "end"}, svg).textContent = fmt(t);
    });
    el("text", {x: (L + W - R) / 2, y: H - 8, "text-anchor": "middle"}, svg).textContent = data.names[xi];
    var yl = el("text", {x: 14, y: (T + H - B) / 2, "text-anchor": "middle",
                         transform: "rotate(-90 14 " + (T + H - B) / 2 + ")"}, svg);
    yl.textContent = data.names[yi];
    // The front (hollow), the reached values (blue, hover / click).
    data.front.forEach(function (f) {
      el("circle", {cx: sx(f[xi]), cy: sy(f[yi]), r: 5, fill: "none", stroke: "#555"}, svg);
    });
    data.values.forEach(function (v, k) {
      var c = el("circle", {cx: sx(v[xi]), cy: sy(v[yi]), r: 3, fill: "#1f77b4", "fill-opacity": 0.45,
                            cursor: "pointer"}, svg);
      c.addEventListener("mousemove", function (e) {
        tip.style.display = "block"; tip.style.left = (e.clientX + 12) + "px"; tip.style.top = (e.clientY + 12) + "px";
        tip.textContent = "p = " + vec(data.prefs[k]) + "  v = " + vec(v) + "  cos = " + fmt(data.cos[k]);
      });
      c.addEventListener("mouseleave", function () { tip.style.display = "none"; });
      c.addEventListener("click", function () { setWeights(data.prefs[k].map(function (x) { return 100 * x; })); });
    });
    // The chosen preference's ray (its two entries on these axes) and the value reached for it.
    var q = data.prefs[chosen], v = data.values[chosen];
    var n = Math.hypot(q[xi], q[yi]);
    if (n > 0) {
      var reach = Math.max(Math.abs(x1), Math.abs(y1), Math.abs(x0), Math.abs(y0)) * 2;
      var ex = q[xi] / n * reach, ey = q[yi] / n * reach;
      var clip = el("clipPath", {id: "plotarea"}, svg);
      el("rect", {x: L, y: T, width: W - L - R, height: H - T - B}, clip);
      el("line", {x1: sx(0), y1: sy(0), x2: sx(ex), y2: sy(ey), stroke: "#d62728", "stroke-dasharray": "6 4",
                  "stroke-width": 1.5, "clip-path": "url(#plotarea)"}, svg);
    }
    el("circle", {cx: sx(v[xi]), cy: sy(v[yi]), r: 8, fill: "#d62728", stroke: "black"}, svg);
    // The legend.
    var lx = W - R + 14, items = [["front", data.front_label], ["value", "reached values v(p), " + data.values.length +
      " test preferences"], ["ray", "ray along the chosen p (its entries on these axes)"],
      ["chosen", "the value reached for the chosen p"]];
    items.forEach(function (item, r) {
      var y = T + 14 + r * 40;
      if (item[0] === "front") { el("circle", {cx: lx, cy: y, r: 5, fill: "none", stroke: "#555"}, svg); }
      if (item[0] === "value") { el("circle", {cx: lx, cy: y, r: 3, fill: "#1f77b4", "fill-opacity": 0.6}, svg); }
      if (item[0] === "ray") { el("line", {x1: lx - 8, x2: lx + 8, y1: y, y2: y, stroke: "#d62728",
                                           "stroke-dasharray": "6 4"}, svg); }
      if (item[0] === "chosen") { el("circle", {cx: lx, cy: y, r: 6, fill: "#d62728", stroke: "black"}, svg); }
      var t = el("text", {x: lx + 14, y: y + 4}, svg);
      var words = item[1].split(" "), line = "", dy = 0;
      words.forEach(function (w) {
        if ((line + " " + w).length > 26) {
          el("tspan", {x: lx + 14, dy: dy}, t).textContent = line; line = w; dy = 13;
        } else { line = line ? line + " " + w : w; }
      });
      el("tspan", {x: lx + 14, dy: dy}, t).textContent = line;
    });
  }

  update();

  // The self-test (address ending in #selftest): move each slider to a corner, check the shown value moves.
  function selfTest() {
    var out = {steps: [], errors: []};
    try {
      for (var i = 0; i < m; i++) {
        var w = sliders.map(function (_, j) { return j === i ? 100 : 0; });
        sliders.forEach(function (s, j) { s.value = String(w[j]); });
        sliders[i].dispatchEvent(new Event("input", {bubbles: true}));
        var expected = vec(data.values[nearest(normalize(w))]);
        out.steps.push({weights: w, pref: document.getElementById("shown-pref").textContent,
                        value: document.getElementById("shown-value").textContent, expected: expected});
      }
      var values = out.steps.map(function (s) { return s.value; });
      out.distinct_values = values.filter(function (v, k) { return values.indexOf(v) === k; }).length;
      out.matches = out.steps.every(function (s) { return s.value === s.expected; });
      out.circles = document.querySelectorAll("#front circle").length;
    } catch (e) {
      out.errors.push(String(e));
    }
    out.errors = out.errors.concat(window.pcrlErrors);
    out.ok = out.errors.length === 0 && out.matches === true && out.distinct_values > 1;
    var node = document.getElementById("selftest-result");
    node.textContent = JSON.stringify(out);
    node.hidden = false;
  }
  if (window.location.hash === "#selftest") { selfTest(); }
})();
"""

__all__ = ["REPORT_FILE", "FIGURES", "report_data", "render_report", "write_report"]
