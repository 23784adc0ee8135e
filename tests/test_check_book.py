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
