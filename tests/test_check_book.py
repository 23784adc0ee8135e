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
        "<table><tr><td>0.5</td><td>-</td></tr></table>"
        '<a href="#downloads">here</a><a href="https://example.org">there</a>'
        '<a href="_images/f.png" download>Figure 1</a></article></body></html>'
    )
    (html / "good.html").write_text(good)
    (html / "executed" / "a.html").write_text(
        "<html><head><title>Same</title></head><body><article>"
        '<img src="../_images/f.png">'
        "<table><tr><td>NaN</td><td>nan</td></tr></table>"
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
    assert "2 table cell(s) read 'NaN'" in bad
    assert "stray cell output: '1664'" in bad
    assert "link does not resolve: ../downloads/data/metrics/missing.json" in bad
    assert "title 'Same' also on executed/b.html" in bad
    assert reports["executed/b.html"].problems == ["title 'Same' also on executed/a.html"]
    landing = reports["intro.html"].problems
    assert landing == ["landing page: section 'does-it-tune' not on the first screen"]
