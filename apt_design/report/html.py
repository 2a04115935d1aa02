"""The report as one self-contained HTML page: figures embedded, a header that says what made it.

The report is written as Markdown lines (``report.md``, readable in any viewer and diffable) and
converted here. The HTML page embeds every figure as a data URI, so ``report.html`` alone, mailed
or copied anywhere, shows everything; after the title and its first section (a report's verdict) come
the run's provenance (date, tool version, git commit, the SHA-256 of every input, folded), a pass/fail
summary of any checks given and a table of contents.
"""

from __future__ import annotations

import base64
import hashlib
import html as h
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Check", "Provenance", "file_sha256", "git_commit", "markdown_to_html", "md_escape"]

_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}


@dataclass(frozen=True)
class Check:
    """One line of the pass/fail summary: what is checked, the value reached and the target."""

    name: str
    value: str
    target: str
    passed: bool


@dataclass(frozen=True)
class Provenance:
    """What made the report: ``date`` (UTC, ISO 8601), tool ``version``, git ``commit`` (or None) and
    ``inputs`` as (path as given, SHA-256) pairs."""

    date: str
    version: str
    commit: str | None
    inputs: tuple[tuple[str, str], ...]


_MD_SPECIAL = re.compile(r"([\\`*|])")  # what ends a table cell, a code span or bold text


def md_escape(text) -> str:
    r"""User text (a label, a description) safe inside one Markdown line or table cell: control characters
    (a newline would start a heading or a row) become spaces; the characters that end a cell, a code span or
    bold text are backslash-escaped.

    Examples
    --------
    >>> md_escape("pi\n# owned | x")
    'pi # owned \\| x'
    """
    flat = " ".join("".join(ch if ch.isprintable() else " " for ch in str(text)).split())
    return _MD_SPECIAL.sub(r"\\\1", flat)


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes, hex.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile(delete=False) as f:
    ...     _ = f.write(b"abc")
    >>> file_sha256(f.name)[:16]
    'ba7816bf8f01cfea'
    >>> os.unlink(f.name)
    """
    d = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            d.update(block)
    return d.hexdigest()


def git_commit(folder) -> str | None:
    """The commit checked out in the git work tree holding ``folder`` (``-dirty`` when it has local
    changes), or None when there is none or git is not installed."""
    try:
        kw = dict(cwd=str(folder), capture_output=True, text=True, timeout=5, check=True)
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], **kw).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], **kw).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (rev + ("-dirty" if dirty else "")) if re.fullmatch(r"[0-9a-f]{7,40}", rev) else None


_HELD = {c: chr(0xE000 + i) for i, c in enumerate("\\`*|")}  # escaped characters held in private-use code points


def _inline(t: str) -> str:
    t = re.sub(r"\\([\\`*|])", lambda m: _HELD[m.group(1)], t)  # md_escape's escapes stay literal
    t = h.escape(t, quote=False)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    for c, held in _HELD.items():
        t = t.replace(held, c)
    return t


def _anchor(text: str, used: set) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    a, k = base, 2
    while a in used:
        a, k = f"{base}-{k}", k + 1
    used.add(a)
    return a


def _image_src(name: str, base_dir) -> str:
    """A data URI of the image when it is a file under ``base_dir``; the name itself otherwise."""
    if base_dir is None:
        return name
    p = Path(base_dir) / name
    mime = _MIME.get(p.suffix.lower())
    if mime is None or not p.is_file():
        return name
    return f"data:{mime};base64," + base64.b64encode(p.read_bytes()).decode("ascii")


_VERDICT_CLASS = {"pass": "pass", "**FAIL**": "fail"}
"""A table cell that is a check's outcome is coloured by its class (green pass, red FAIL)."""


def _cell(c: str) -> str:
    cls = _VERDICT_CLASS.get(c.strip())
    return f'<td class="{cls}">{_inline(c)}</td>' if cls else f"<td>{_inline(c)}</td>"


def _table(rows) -> str:
    head, rest = rows[0], rows[1:]
    return ("<table><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr>"
            + "".join("<tr>" + "".join(_cell(c) for c in r) + "</tr>" for r in rest) + "</table>")


def _body(lines, base_dir, toc: list) -> list[str]:
    body, i, used = [], 0, set()
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            n = len(ln) - len(ln.lstrip("#"))
            text = ln[n:].strip()
            a = _anchor(text, used)
            if n == 2:
                toc.append((a, text))
            body.append(f'<h{n} id="{a}">{_inline(text)}</h{n}>')
        elif ln.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                if not re.fullmatch(r"\|(\s*-+\s*\|)+", lines[i].replace(":", "")):
                    rows.append([c.strip() for c in re.split(r"(?<!\\)\|", lines[i].strip()[1:-1])])
                i += 1
            body.append(_table(rows))
            continue
        elif ln.startswith("!["):
            m = re.match(r"!\[(.*?)\]\((.*?)\)", ln)
            if m:
                body.append(f'<figure><img src="{h.escape(_image_src(m.group(2), base_dir))}" '
                            f'alt="{h.escape(m.group(1))}"><figcaption>{_inline(m.group(1))}</figcaption></figure>')
        elif ln.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            body.append("<ul>" + "".join(items) + "</ul>")
            continue
        elif ln.strip():
            body.append(f"<p>{_inline(ln)}</p>")
        i += 1
    return body


def _header(provenance: Provenance | None, checks) -> list[str]:
    out = []
    if checks:
        n_ok = sum(c.passed for c in checks)
        verdict = "all checks pass" if n_ok == len(checks) else f"{len(checks) - n_ok} of {len(checks)} checks FAIL"
        rows = "".join(f'<tr class="{"pass" if c.passed else "fail"}"><td>{_inline(c.name)}</td><td>{_inline(c.value)}'
                       f'</td><td>{_inline(c.target)}</td><td>{"pass" if c.passed else "FAIL"}</td></tr>'
                       for c in checks)
        out.append(f'<h2 id="summary">Summary: {verdict}</h2><table><tr><th>check</th><th>value</th>'
                   f"<th>target</th><th></th></tr>{rows}</table>")
    if provenance is not None:  # one line on the first screen; the inputs' hashes folded under it
        rows = [[f"input `{p}`", f"SHA-256 `{s}`"] for p, s in provenance.inputs]
        out.append(f'<p class="prov">Made {h.escape(provenance.date)} by apt-design {h.escape(provenance.version)}, '
                   f'git commit {h.escape(provenance.commit or "– (not a git work tree)")}.</p>'
                   f'<details class="prov"><summary>provenance: {len(rows)} input(s) with their SHA-256</summary>'
                   + _table([["input", "SHA-256"]] + rows) + "</details>")
    return out


def markdown_to_html(lines, title: str, *, base_dir=None, provenance: Provenance | None = None,
                     checks=()) -> str:
    """The report's own small Markdown (headings, paragraphs, lists, pipe tables, images) as one HTML page.

    Images found under ``base_dir`` are embedded as data URIs; a provenance table, the pass/fail
    summary of ``checks`` and a table of contents (the ``##`` headings) follow the title.

    Examples
    --------
    >>> html = markdown_to_html(["# T", "", "| a | b |", "|---|---|", "| 1 | 2 |", "", "![f](f.png)"], "T")
    >>> "<table>" in html and "<td>1</td>" in html and '<img src="f.png"' in html
    True
    """
    toc: list = []
    body = _body(list(lines), base_dir, toc)
    head = _header(provenance, list(checks))
    if toc:
        head.append('<nav><b>Contents</b><ul>' + "".join(f'<li><a href="#{a}">{_inline(t)}</a></li>' for a, t in toc)
                    + "</ul></nav>")
    if body and body[0].startswith("<h1"):  # the title, then the first section (a report's verdict), then the rest
        first = next((i for i, b in enumerate(body[2:], 2) if b.startswith("<h2")), len(body)) \
            if len(body) > 1 and body[1].startswith('<h2 id="verdict"') else 1
        body = body[:first] + head + body[first:]
    else:
        body = head + body
    style = ("body{font-family:sans-serif;max-width:72em;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .5em}"
             "th{background:#eee}img{max-width:100%}code{background:#f4f4f4}figure{margin:1em 0}"
             "figcaption{color:#444;font-size:.9em}tr.pass td:last-child{color:#070}"
             "tr.fail td:last-child{color:#b00;font-weight:bold}td.pass{color:#070}td.fail{color:#b00;font-weight:bold}.prov td{font-size:.85em}.prov{font-size:.9em;color:#333}"
             "table{display:block;max-width:100%;overflow-x:auto}td{overflow-wrap:anywhere}"
             "body{padding:0 1em}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{h.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
