"""pcrl report: one self-contained page, checked in a real headless browser (Debian's chromium)."""

from __future__ import annotations

import base64
import html
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from test_plots import synthetic_run

from pcrl import cli, report

#: Browsers tried in order; PCRL_CHROMIUM names another one.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _browser() -> str:
    """The headless browser's path; a failure that says how to install one when there is none."""
    names = [os.environ["PCRL_CHROMIUM"]] if os.environ.get("PCRL_CHROMIUM") else list(BROWSERS)
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    pytest.fail(
        "the report's browser test needs chromium: apt-get install -y chromium "
        "(or set PCRL_CHROMIUM to a Chrome/Chromium binary)"
    )


def _dump_dom(page, fragment: str = "") -> tuple[str, str]:
    """The DOM of a page after its scripts ran (headless chromium --dump-dom), and the browser's stderr."""
    url = page.resolve().as_uri() + fragment
    out = subprocess.run(
        [
            _browser(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout, out.stderr


def _selftest(dom: str) -> dict:
    found = re.search(r'<pre id="selftest-result">(.*?)</pre>', dom, re.S)
    assert found, "the page did not run its self-test"
    return json.loads(html.unescape(found.group(1)))


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A report of a synthetic 3-objective run (the perfectly aligned policy's values), with selection."""
    run = tmp_path_factory.mktemp("report") / "run"
    synthetic_run(run, select=True)
    path = report.write_report(run)
    return run, path


def test_page_is_self_contained(page):
    run, path = page
    text = path.read_text()
    assert path == run / "report.html"
    # No network: no external script, style, image or link; every image is inline base64 PNG.
    assert not re.search(r'(src|href)\s*=\s*["\']?(https?:)?//', text)
    assert "<link" not in text and "@import" not in text and "fetch(" not in text and "XMLHttpRequest" not in text
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == 5 and all(base64.b64decode(img)[:4] == b"\x89PNG" for img in images)
    # The data the script reads is the run's eval.json.
    data = json.loads(
        re.search(r'<script type="application/json" id="pcrl-data">(.*?)</script>', text, re.S)
        .group(1)
        .replace("<\\/", "</")
    )
    evaluation = json.loads((run / "eval.json").read_text())
    np.testing.assert_allclose(data["values"], evaluation["values"], rtol=1e-5)
    assert data["prefs"] == evaluation["prefs"] and data["names"] == ["Protein", "Carbs", "Fats"]
    assert len(data["front"]) == 24
    # The summary, the metrics table with meanings, the config and the paper.
    assert "[eval/hypervolume, eval/hv_fraction]" in text and "eval/cosine_similarity</code>" in text
    assert "mean over the test preferences of cos(p, v(p))" in text
    assert "<code>algo.entropy_coef</code>" in text or "<code>ppo.entropy_coef</code>" in text
    assert "Paper, Table 1 (preco, 3 objectives" in text
    assert "nearest of the 66 test preferences" in text


def test_page_loads_without_errors_and_the_slider_moves_the_value(page):
    _, path = page
    dom, stderr = _dump_dom(path, "#selftest")
    result = _selftest(dom)
    assert result["errors"] == [] and "Uncaught" not in stderr
    # Each slider moved to a corner: the shown preference is that corner and the value is eval.json's for it.
    assert [step["pref"] for step in result["steps"]] == ["[1, 0, 0]", "[0, 1, 0]", "[0, 0, 1]"]
    assert result["matches"] is True and result["distinct_values"] == 3 and result["ok"] is True
    # The front view drew the front (24) and every reached value (66), plus the chosen value.
    assert result["circles"] >= 24 + 66 + 1


def test_page_without_selftest_shows_the_uniform_preference(page):
    _, path = page
    dom, stderr = _dump_dom(path)
    assert "Uncaught" not in stderr
    assert '<pre id="selftest-result" hidden=""></pre>' in dom
    shown = re.search(r'<td id="shown-pref">(.*?)</td>', dom).group(1)
    # The sliders start equal: the nearest test preference to (1/3, 1/3, 1/3) on the 0.1 grid.
    assert sorted(json.loads(shown)) == [0.3, 0.3, 0.4]


def test_report_command_writes_the_page_and_rejects_a_missing_directory(tmp_path, capsys):
    run = tmp_path / "run"
    synthetic_run(run)
    assert cli.main(["report", str(run), "--out", str(tmp_path / "page.html")]) == 0
    captured = capsys.readouterr()
    assert f"wrote {tmp_path / 'page.html'}" in captured.out
    assert "drawing values_3d.png, values_pairs.png ..." in captured.err
    # The figures are current now: a second report draws nothing.
    assert cli.main(["report", str(run)]) == 0
    assert "drawing" not in capsys.readouterr().err
    assert cli.main(["report", str(tmp_path / "missing")]) == 2
    assert "'" + str(tmp_path / "missing") + "' does not exist" in capsys.readouterr().err


def test_report_of_a_sweep_directory_is_the_sweeps_report(tmp_path, capsys, monkeypatch):
    import pcrl.sweep

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text("{}")
    calls = []
    monkeypatch.setattr(
        pcrl.sweep, "write_report", lambda path: calls.append(path) or [path / "report" / "a.md"], raising=False
    )
    assert cli.main(["report", str(sweep)]) == 0
    assert calls == [sweep]
    assert f"wrote {sweep / 'report' / 'a.md'}" in capsys.readouterr().out


def test_a_script_error_reaches_the_selftest_and_the_page(page, tmp_path):
    # The check above could fail: a page whose script throws reports the error instead of a result.
    _, path = page
    broken = tmp_path / "broken.html"
    broken.write_text(
        path.read_text().replace("var m = data.names.length;", "var m = data.names.length; notAFunction();", 1)
    )
    dom, _ = _dump_dom(broken, "#selftest")
    result = _selftest(dom)
    assert result["ok"] is False and any("notAFunction" in e for e in result["errors"])
    assert "Script errors: " in dom
