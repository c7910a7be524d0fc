"""REPORT.html: REPORT.md as HTML with every figure inline (one file to mail or archive)."""

from __future__ import annotations

import base64
import re
from pathlib import Path

__all__ = ["write_html"]


def write_html(report_md: Path) -> Path:
    """Write REPORT.html beside ``report_md`` with its PNG figures inline; returns its path."""
    import markdown

    html_body = markdown.markdown(report_md.read_text(), extensions=["tables"])

    def inline(match: re.Match) -> str:
        src = match.group(1)
        path = report_md.parent / src
        if path.is_file():
            data = base64.b64encode(path.read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'
        return match.group(0)

    html_body = re.sub(r'src="([^"]+\.png)"', inline, html_body)
    style = ("body{font-family:sans-serif;max-width:960px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
             "img{max-width:100%}")
    path = report_md.with_suffix(".html")
    path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>famcli reproduction</title>"
                    f"<style>{style}</style></head><body>{html_body}</body></html>\n")
    return path
