#!/usr/bin/env python3
"""Checks the links of the built user guide (`mdbook build docs`, issue 27).

Usage: book_links.py [BOOK_DIR]   (default target/book, docs/book.toml's build-dir)

Every `href` and `src` of every page of BOOK_DIR that is not an absolute URL (`http:`, `https:`,
`mailto:`, `data:`, `javascript:`) must name a file inside BOOK_DIR, and a `#fragment` an element id
of that page. A link that leaves the book (a chapter linking `../../README.md` reads on GitHub but is
a 404 in the built book) is an error: name a repository file in code font instead, or link the
chapter that holds its content. print.html (every chapter on one page, links rewritten by mdBook)
is checked too.

Exit status: 0 every link resolves; 1 a link does not (each printed as `page: link: why`);
2 BOOK_DIR holds no page. Python standard library only.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

EXTERNAL = ("http:", "https:", "mailto:", "data:", "javascript:", "//")


class Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name") and (name == "id" or tag == "a"):
                self.ids.add(value)
            elif name in ("href", "src"):
                self.links.append(value)


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def main() -> int:
    book = Path(sys.argv[1] if len(sys.argv) > 1 else "target/book").resolve()
    pages = sorted(book.rglob("*.html"))
    if not pages:
        print(f"book_links.py: no .html page under {book} (run `mdbook build docs` first)")
        return 2
    parsed = {p: parse(p) for p in pages}
    errors = 0
    checked = 0
    for page, content in parsed.items():
        for link in content.links:
            if link.startswith(EXTERNAL) or link == "":
                continue
            checked += 1
            parts = urlsplit(link)
            if parts.scheme:
                print(f"{page.relative_to(book)}: {link}: unknown scheme")
                errors += 1
                continue
            if parts.path == "":
                target = page
            elif parts.path.startswith("/"):  # site-absolute (404.html): the book served at its root
                target = (book / unquote(parts.path).lstrip("/")).resolve()
            else:
                target = (page.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if book not in target.parents and target != book:
                print(f"{page.relative_to(book)}: {link}: leaves the book ({target})")
                errors += 1
                continue
            if not target.is_file():
                print(f"{page.relative_to(book)}: {link}: no such file in the book")
                errors += 1
                continue
            if parts.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else parse(target).ids
                if unquote(parts.fragment) not in ids:
                    print(f"{page.relative_to(book)}: {link}: no id `{parts.fragment}` in {target.name}")
                    errors += 1
    print(f"book_links.py: {len(pages)} pages, {checked} local links, {errors} broken")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
