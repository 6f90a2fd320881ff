"""A report as a value: figures, tables and metadata, with its renderers (HTML, Markdown, SVG, PNG).

A :class:`Report` is what :func:`~.assemble.build_report` returns; nothing here
touches the disk (:mod:`.folder` does, atomically), so a web service can
serve the same report's :meth:`Report.html` and :meth:`Report.svg` as they
are. The HTML is self-contained: every figure inline as SVG, the style in
the page, no script, and no URL outside the page.
"""

from __future__ import annotations

import html
import io
import re
from dataclasses import dataclass, field
from typing import Any

from . import style


@dataclass(frozen=True, eq=False)
class FigureEntry:
    """One figure of a report: its file stem, title and caption, and the matplotlib Figure."""

    name: str
    title: str
    caption: str
    figure: Any


@dataclass(frozen=True)
class Table:
    """A table of a report: column names and rows of text; ``row_ids`` are anchors the figures link to."""

    name: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    row_ids: tuple[str, ...] = ()
    note: str = ""


@dataclass(frozen=True, eq=False)
class Report:
    """A report: a title, metadata, figures and tables, in reading order.

    Attributes
    ----------
    title : str
    metadata : dict of str to str
        What was run, on which problem and model, and by which version.
    figures : tuple of FigureEntry
    tables : tuple of Table
    notes : tuple of str
        Paragraphs printed under the title.
    """

    title: str
    metadata: dict[str, str]
    figures: tuple[FigureEntry, ...]
    tables: tuple[Table, ...] = ()
    notes: tuple[str, ...] = ()
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def figure(self, name: str) -> Any:
        """The matplotlib Figure called ``name``."""
        for f in self.figures:
            if f.name == name:
                return f.figure
        raise KeyError(f"no figure {name!r}; the report has {[f.name for f in self.figures]}")

    def svg(self, name: str) -> str:
        """The SVG text of one figure (rendered once)."""
        key = f"svg:{name}"
        if key not in self._cache:
            self._cache[key] = _render(self.figure(name), "svg").decode("utf-8")
        return self._cache[key]

    def png(self, name: str) -> bytes:
        """The PNG bytes of one figure (rendered once)."""
        key = f"png:{name}"
        if key not in self._cache:
            self._cache[key] = _render(self.figure(name), "png")
        return self._cache[key]

    def files(self, parallel: bool = False) -> dict[str, bytes]:
        """Every file of the report's folder, by name: ``index.html``, ``report.md``, and each figure's SVG and PNG.

        ``parallel``: the PNGs are drawn in a forked child while this process
        draws the SVGs (:mod:`.parallel`; serially where a fork is not safe).
        The files are the same either way.
        """
        from .parallel import Forked

        todo = [(f.name, f.figure) for f in self.figures if f"png:{f.name}" not in self._cache] if parallel else []
        with Forked(todo, lambda fig: _render(fig, "png")) as child:
            out = {"index.html": self.html().encode("utf-8"), "report.md": self.markdown().encode("utf-8")}
            for name, data in child.result().items():
                self._cache[f"png:{name}"] = data
        for f in self.figures:
            out[f"{f.name}.svg"] = self.svg(f.name).encode("utf-8")
            out[f"{f.name}.png"] = self.png(f.name)
        return out

    def html(self) -> str:
        """The self-contained page: figures inline as SVG, no script, no external reference."""
        return _HTML.format(title=_e(self.title), css=_CSS, body=self._html_body())

    def _html_body(self) -> str:
        parts = [f"<h1>{_e(self.title)}</h1>", _html_meta(self.metadata)]
        parts += [f"<p>{_e(n)}</p>" for n in self.notes]
        if self.figures:
            parts.append("<nav><p>" + " · ".join(f'<a href="#fig-{f.name}">{_e(f.title)}</a>' for f in self.figures)
                         + "</p></nav>")
        rows = {rid: "; ".join(f"{c}: {v}" for c, v in zip(t.columns, row))
                for t in self.tables for rid, row in zip(t.row_ids, t.rows) if rid}
        for f in self.figures:
            parts.append(f'<figure id="fig-{f.name}"><h2>{_e(f.title)}</h2>{inline_svg(self.svg(f.name), f.name, rows)}'
                         f"<figcaption>{_e(f.caption)}</figcaption></figure>")
        parts += [_html_table(t) for t in self.tables]
        return "\n".join(parts)

    def markdown(self) -> str:
        """The report as Markdown, each figure by its SVG file beside it."""
        lines = [f"# {self.title}", ""]
        lines += [f"- **{k}**: {v}" for k, v in self.metadata.items()] + [""]
        for n in self.notes:
            lines += [n, ""]
        for f in self.figures:
            lines += [f"## {f.title}", "", f"![{f.title}]({f.name}.svg)", "", f.caption, ""]
        for t in self.tables:
            lines += _md_table(t)
        return "\n".join(lines).rstrip() + "\n"


def _render(fig: Any, fmt: str) -> bytes:
    """The figure's bytes in ``fmt``, in the house style; the figure stays open (a report may render it twice)."""
    with style.house_style():
        buf = io.BytesIO()
        # no metadata: no date (two runs give the same file) and no links to the metadata vocabularies
        if fmt == "png":  # zlib's fastest level: a third of the encoding time, files about a fifth larger
            fig.savefig(buf, format="png", pil_kwargs={"compress_level": 1})
        else:
            fig.savefig(buf, format=fmt, metadata={"Date": None} if fmt == "svg" else None)
    return buf.getvalue()


_PROLOGUE = re.compile(r"\A.*?(?=<svg)", re.S)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.S)
# Each pattern starts with a literal, which the regex engine scans for quickly: a leading \s+ or \b made the
# three passes over a megabyte of SVG cost 0.1 s. What those two meant is checked by hand (_boundary, _drop_xmlns).
_XMLNS = re.compile(r'xmlns(?::\w+)?="[^"]*"')
_IDS = re.compile(r'id="([^"]+)"')
_LINKS = re.compile(r'<a xlink:href="#([^"]+)"[^>]*>')
_REFS = re.compile(r'(id="|url\(#|href="#)([^")]+)')
_WORD = re.compile(r"\w")


def inline_svg(svg: str, prefix: str, hover: dict[str, str] | None = None) -> str:
    """An SVG document made an element of an HTML page: no prologue, metadata or namespace URLs, ids made unique.

    HTML parses ``svg`` and ``xlink:href`` without namespace declarations,
    and two figures of one page must not share the ids their clip paths use.
    A link to a row of the page (a front's marker) gets that row's text as
    its hover text (``hover``: row id to text).
    """
    s = _METADATA.sub("", _PROLOGUE.sub("", svg, count=1))
    s = _drop_xmlns(s).replace(' target="_blank"', "")  # a marker's link is to a row of this page: stay on it
    ids = {m[1] for m in _IDS.finditer(s) if _boundary(s, m.start())}

    def ref(m: re.Match[str]) -> str:
        # a reference to one of the figure's own ids gets the prefix too; a link to the page (a table row) does not
        if m[1] == 'id="':
            return f"{m[1]}{prefix}-{m[2]}" if _boundary(s, m.start()) else m[0]
        return f"{m[1]}{prefix}-{m[2]}" if m[2] in ids else m[0]

    s = _REFS.sub(ref, s)
    if hover:
        s = _LINKS.sub(lambda m: m[0] + (f"<title>{_e(hover[m[1]])}</title>" if m[1] in hover else ""), s)
    return s


def _boundary(s: str, i: int) -> bool:
    """Whether a word starts at ``s[i]`` (regex ``\\b`` before a letter): no word character just before it."""
    return i == 0 or _WORD.match(s, i - 1) is None


def _drop_xmlns(s: str) -> str:
    """``s`` without its namespace declarations, each with the white space before it (one without any is kept)."""
    parts, last = [], 0
    for m in _XMLNS.finditer(s):
        j = m.start()
        while j > last and s[j - 1].isspace():
            j -= 1
        if j < m.start():
            parts.append(s[last:j])
            last = m.end()
    return "".join(parts) + s[last:]


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _html_meta(meta: dict[str, str]) -> str:
    rows = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in meta.items())
    return f'<table class="meta">{rows}</table>'


def _html_table(t: Table) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in t.columns)
    body = []
    for i, row in enumerate(t.rows):
        rid = t.row_ids[i] if i < len(t.row_ids) and t.row_ids[i] else ""
        attr = f' id="{_e(rid)}"' if rid else ""
        body.append(f"<tr{attr}>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>")
    note = f"<p>{_e(t.note)}</p>" if t.note else ""
    return (f'<section id="table-{_e(t.name)}"><h2>{_e(t.title)}</h2>{note}<table><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></section>")


def _md_cell(x: str) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_table(t: Table) -> list[str]:
    lines = [f"## {t.title}", ""]
    if t.note:
        lines += [t.note, ""]
    lines.append("| " + " | ".join(_md_cell(c) for c in t.columns) + " |")
    lines.append("|" + "---|" * len(t.columns))
    for i, row in enumerate(t.rows):
        rid = t.row_ids[i] if i < len(t.row_ids) else ""
        cells = [_md_cell(c) for c in row]
        if rid and cells:
            cells[0] = f'<a id="{rid}"></a>{cells[0]}'
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; max-width: 62rem; margin: 1.5rem auto;
       padding: 0 1rem; color: #222; line-height: 1.45; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.15rem; margin-top: 1.6rem; }
figure { margin: 1.2rem 0; break-inside: avoid; }
figure svg { width: 100%; height: auto; max-width: 58rem; display: block; }
figcaption { font-size: 0.9rem; color: #444; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.6rem 0; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.45rem; text-align: left; vertical-align: top; }
table.meta th { background: #f3f3f3; }
tr:target { background: #fff3b0; }
nav a { white-space: nowrap; }
@media print { body { max-width: none; margin: 0; } nav { display: none; } figure svg { max-width: 100%; } }
"""

_HTML = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{css}</style>
</head>
<body>
{body}
</body>
</html>
"""
