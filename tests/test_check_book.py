"""The browser checker itself catches what it claims to catch."""

import pytest

from tests.conftest import load_script

check = load_script("check_book")

needs_browser = pytest.mark.skipif(check.chromium_path() is None, reason="no Chromium")


@needs_browser
def test_checker_flags_broken_pages(tmp_path):
    html = tmp_path / "html"
    (html / "executed").mkdir(parents=True)
    (html / "index.html").write_text("<html><body><p>fine</p></body></html>")
    (html / "executed" / "05_train.html").write_text(
        "<html><body><p>raw $$x^2$$ left</p><img src='missing.png'>"
        "<script>console.error('boom')</script>"
        "<img src='https://example.org/remote.png'></body></html>"
    )
    reports = {r.page: r for r in check.check_book(html, tmp_path / "shots")}
    assert reports["index.html"].problems == []
    bad = " | ".join(reports["executed/05_train.html"].problems)
    assert "raw TeX" in bad
    assert "image does not decode: missing.png" in bad
    assert "console error: boom" in bad
    assert "request failed: https://example.org/remote.png" in bad  # offline: blocked
    assert (tmp_path / "shots" / "landing.png").is_file()


@needs_browser
def test_checker_flags_each_defect_class_of_a_readers_book(tmp_path):
    """Duplicate titles, NaN cells, stray outputs, broken local links, figures that do not
    open on click and a landing page whose answers start below the first screen."""
    html = tmp_path / "html"
    (html / "executed").mkdir(parents=True)
    (html / "_images").mkdir()
    pixel = (
        b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00"
        b"\x00\x1f\x15\xc4\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N"
        b"\x00\x00\x00\x00IEND\xaeB`\x82"
    )
    (html / "_images" / "f.png").write_bytes(pixel)
    (html / "index.html").write_text(
        '<html><head><meta http-equiv="Refresh" content="0; url=intro.html" /></head></html>'
    )
    (html / "intro.html").write_text(
        "<html><head><title>Landing</title></head><body><article>"
        '<section id="what-does-it-recommend"><h2>What</h2></section>'
        '<div style="height:2000px"></div><section id="does-it-tune"><h2>Tune</h2></section>'
        "</article></body></html>"
    )
    good = (
        "<html><head><title>Good</title></head><body><article>"
        '<a href="_images/f.png"><img src="_images/f.png"></a>'
        "<table><tr><th>final regret (median)</th><th>d_plant</th><td>0.5</td><td>-</td>"
        "</tr></table>"
        '<div style="overflow-x: auto"><table style="width:2000px"><tr><td>wide</td></tr>'
        "</table></div>"
        '<a href="#downloads">here</a><a href="https://example.org">there</a>'
        '<a href="_images/f.png" download>Figure 1</a></article></body></html>'
    )
    (html / "good.html").write_text(good)
    (html / "executed" / "a.html").write_text(
        "<html><head><title>Same</title></head><body><article>"
        '<img src="../_images/f.png">'
        "<p>an output whose math was not typeset: $S_{best}$ at i = 30</p>"
        "<table><tr><td>NaN</td><td>nan</td></tr></table>"
        "<table><tr><th>final_regret_median</th><th>d_plant</th></tr></table>"
        '<div style="width:300px"><table style="width:2000px"><tr><td>wide</td></tr></table>'
        "</div>"
        '<div class="cell_output"><div class="output stream"><pre>1664</pre></div></div>'
        '<a href="../downloads/data/metrics/missing.json">metrics</a>'
        "</article></body></html>"
    )
    (html / "executed" / "b.html").write_text(
        "<html><head><title>Same</title></head><body><p>b</p></body></html>"
    )
    reports = {r.page: r for r in check.check_book(html)}
    assert reports["good.html"].problems == []
    assert reports["index.html"].problems == []  # a redirect has no title of its own
    bad = " | ".join(reports["executed/a.html"].problems)
    assert "figure does not open on click: ../_images/f.png" in bad
    assert "raw TeX in the text: ...an output whose math was not typeset: $S_{best}$" in bad
    assert "2 table cell(s) read 'NaN'" in bad
    assert "table header(s) in snake_case: final_regret_median" in bad  # d_plant is a name
    assert "1 table(s) cut off at the page's width" in bad
    assert "stray cell output: '1664'" in bad
    assert "link does not resolve: ../downloads/data/metrics/missing.json" in bad
    assert "title 'Same' also on executed/b.html" in bad
    assert reports["executed/b.html"].problems == ["title 'Same' also on executed/a.html"]
    landing = reports["intro.html"].problems
    assert landing == ["landing page: section 'does-it-tune' not on the first screen"]


SVG = (
    '<svg xmlns="http://www.w3.org/2000/svg" width="576pt" height="288pt" '
    'viewBox="0 0 576 288">'
    '<g id="text_1"><text x="20" y="40" style="font: 12px \'DejaVu Sans\'">a readable title</text>'
    "</g>"
    '<g id="text_2"><text x="20" y="100" style="font: {small}px \'DejaVu Sans\'">tick 0.5</text>'
    "</g>"
    '<g id="text_3"><text x="20" y="200" style="font: 12px \'DejaVu Sans\'">-7.0 pp</text></g>'
    '<g id="text_4"><text x="30" y="202" style="font: 12px \'DejaVu Sans\'">axis label</text></g>'
    '<g id="text_5"><text transform="translate(300 250) rotate(-30)" '
    "style=\"font: 12px 'DejaVu Sans'\">slanted one</text></g>"
    '<g id="text_6"><text transform="translate(305 252) rotate(-30)" '
    "style=\"font: 12px 'DejaVu Sans'\">slanted two</text></g>"
    '<g id="text_7"><text x="400" y="40" style="font: 12px \'DejaVu Sans\'">'
    '<tspan x="400" y="40">10</tspan><tspan x="414" y="34" style="font-size: {script}px">'
    "-1</tspan></text></g>"
    "</svg>"
)


@needs_browser
def test_checker_flags_small_and_overlapping_text_in_svg_figures(tmp_path):
    """An SVG shown at 688 px of its 576 user units: 5 units render at 6.0 px (flagged),
    8 units at 9.6 px (not); a superscript of 4 units at 4.8 px (flagged: below 0.7 x 8);
    two upright labels overprint (flagged), slanted ones are left alone (their boxes are
    not their outlines)."""
    html = tmp_path / "html"
    (html / "_images").mkdir(parents=True)
    (html / "_images" / "small.svg").write_text(
        SVG.replace("{small}", "5").replace("{script}", "4")
    )
    (html / "_images" / "fine.svg").write_text(
        SVG.replace("{small}", "8")
        .replace("{script}", "8")
        .replace('x="30" y="202"', 'x="300" y="120"')
    )
    page = (
        "<html><head><title>{t}</title></head><body><article>"
        '<a href="_images/{f}.svg"><img src="_images/{f}.svg" style="width:688px"></a>'
        "</article></body></html>"
    )
    (html / "bad.html").write_text(page.format(t="Bad", f="small"))
    (html / "good.html").write_text(page.format(t="Good", f="fine"))
    reports = {r.page: r for r in check.check_book(html)}
    assert reports["good.html"].problems == []
    bad = reports["bad.html"].problems
    assert any(
        p.startswith("text renders at 6.0 px (< 8) in _images/small.svg: 'tick 0.5'") for p in bad
    ), bad
    assert "text labels overlap in _images/small.svg: '-7.0 pp' and 'axis label'" in bad
    assert "sub/superscript renders at 4.8 px (< 5.6) in _images/small.svg: '10-1'" in bad
    assert not any("slanted" in p for p in bad)
    assert len(bad) == 3
