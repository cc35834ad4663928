"""One self-contained HTML report: inline CSS, PNG images embedded as base64 data URIs, no
external resources, so the file can be mailed or archived alone.

``write_html(out_dir, title, sections)`` renders each section's Markdown with
:func:`markdown_to_html`, a converter for the subset the evaluation emits: ``#`` headings, pipe
tables (header row, ``|---|`` separator, body rows), ``-`` bullet lists, paragraphs, and inline
``code``, ``**bold**``, ``*italic*`` and ``![alt](local.png)`` (embedded like the section images).
Anything else is kept as escaped text.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from pregrasp.errors import StageError
from pregrasp.io.atomic_write import write_text

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 70em;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { border-bottom: 2px solid #ddd; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #eee; padding-bottom: .15em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: 1em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .3em .6em; text-align: right; }
th { background: #f3f3f3; }
td:first-child, th:first-child { text-align: left; }
tbody tr:nth-child(even) { background: #fafafa; }
code { background: #f3f3f3; padding: 0 .2em; border-radius: 3px; }
figure { margin: 1em 0; }
img { max-width: 100%; height: auto; }
""".strip()

_TABLE_SEP = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
_IMG = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")


def data_uri(png: Path) -> str:
    """``data:image/png;base64,...`` of a PNG file; StageError if it is missing or not a PNG."""
    try:
        data = Path(png).read_bytes()
    except FileNotFoundError:
        raise StageError("report image not found", path=png) from None
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        raise StageError("report image is not a PNG", path=png)
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _inline(text: str, base: Path | None) -> str:
    """Escape one line of text and render the inline Markdown we emit."""
    out, last = [], 0
    for m in _IMG.finditer(text):
        out.append(_inline_plain(text[last:m.start()]))
        alt, src = m.group(1), m.group(2)
        if base is not None and not re.match(r"^[a-z]+:", src):
            out.append(f'<img alt="{html.escape(alt)}" src="{data_uri(base / src)}">')
        else:  # no external resources: a remote image stays its alt text
            out.append(html.escape(alt))
        last = m.end()
    out.append(_inline_plain(text[last:]))
    return "".join(out)


def _inline_plain(text: str) -> str:
    parts = re.split(r"(`[^`]+`)", text)
    out = []
    for p in parts:
        if len(p) > 1 and p.startswith("`") and p.endswith("`"):
            out.append(f"<code>{html.escape(p[1:-1])}</code>")
        else:
            e = html.escape(p)
            e = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", e)
            e = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", e)
            out.append(e)
    return "".join(out)


def _cells(line: str) -> list[str]:
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|"):
        s = s[:-1]
    return [c.strip() for c in s.split("|")]


def _table(lines: list[str], base: Path | None) -> str:
    head, body = _cells(lines[0]), [_cells(x) for x in lines[2:]]
    th = "".join(f"<th>{_inline(c, base)}</th>" for c in head)
    rows = []
    for r in body:
        r = (r + [""] * len(head))[:len(head)]
        rows.append("<tr>" + "".join(f"<td>{_inline(c, base)}</td>" for c in r) + "</tr>")
    return f"<table>\n<thead><tr>{th}</tr></thead>\n<tbody>\n" + "\n".join(rows) + "\n</tbody>\n</table>"


def markdown_to_html(md: str, base: Path | None = None) -> str:
    """HTML for the Markdown subset in the module doc; local images resolve against ``base``
    (left as alt text when ``base`` is None)."""
    lines = md.splitlines()
    out: list[str] = []
    para: list[str] = []

    def flush():
        if para:
            out.append("<p>" + " ".join(_inline(x, base) for x in para) + "</p>")
            para.clear()

    i = 0
    while i < len(lines):
        line = lines[i]
        s = line.strip()
        if not s:
            flush()
            i += 1
        elif m := re.match(r"^(#{1,6})\s+(.*?)\s*#*$", s):
            flush()
            k = len(m.group(1))
            out.append(f"<h{k}>{_inline(m.group(2), base)}</h{k}>")
            i += 1
        elif s.startswith("|") and i + 1 < len(lines) and _TABLE_SEP.match(lines[i + 1].strip()):
            flush()
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                j += 1
            out.append(_table([x.strip() for x in lines[i:j]], base))
            i = j
        elif re.match(r"^[-*]\s+", s):
            flush()
            items = []
            while i < len(lines) and re.match(r"^[-*]\s+", lines[i].strip()):
                item = re.sub(r"^[-*]\s+", "", lines[i].strip())
                items.append(f"<li>{_inline(item, base)}</li>")
                i += 1
            out.append("<ul>\n" + "\n".join(items) + "\n</ul>")
        else:
            para.append(s)
            i += 1
    flush()
    return "\n".join(out)


def write_html(out_dir: Path, title: str, sections: list[dict]) -> Path:
    """Write ``out_dir/report.html`` and return its path.

    ``sections``: each ``{"title": str, "markdown": str, "images": [PNG paths relative to
    out_dir]}`` (``markdown`` and ``images`` optional), rendered in order as a heading, the
    Markdown, then the images as figures. StageError names a missing or non-PNG image."""
    out_dir = Path(out_dir)
    body = [f"<h1>{html.escape(title)}</h1>"]
    for sec in sections:
        body.append(f'<section>\n<h2>{html.escape(str(sec.get("title", "")))}</h2>')
        if sec.get("markdown"):
            body.append(markdown_to_html(sec["markdown"], out_dir))
        for img in sec.get("images") or []:
            name = html.escape(Path(img).stem)
            body.append(f'<figure><img alt="{name}" src="{data_uri(out_dir / img)}"></figure>')
        body.append("</section>")
    doc = ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
           f"<title>{html.escape(title)}</title>\n<style>\n{CSS}\n</style>\n</head>\n<body>\n"
           + "\n".join(body) + "\n</body>\n</html>\n")
    path = out_dir / "report.html"
    write_text(path, doc)
    return path


__all__ = ["markdown_to_html", "write_html"]
