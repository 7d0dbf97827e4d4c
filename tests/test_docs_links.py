"""Every relative markdown link of the user and developer documentation resolves.

README.md, DEVELOPERS.md and docs/*.md: each relative link `[text](target)` points at a file or
directory that exists, and a `#anchor` at a heading of its page (GitHub's heading slugs). Every
docs/*.md page is reachable from the README.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', ROOT / 'DEVELOPERS.md', *sorted((ROOT / 'docs').glob('*.md'))]
LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)')
FENCE = re.compile(r'^(```|~~~).*?^\1', re.MULTILINE | re.DOTALL)
CODE_SPAN = re.compile(r'`[^`\n]*`')
HEADING = re.compile(r'^#{1,6}\s+(.+?)\s*#*\s*$', re.MULTILINE)


def prose(text: str) -> str:
    """The text without fenced code blocks and code spans, where brackets are not links."""
    return CODE_SPAN.sub('', FENCE.sub('', text))


def slugs(path: Path) -> set[str]:
    """GitHub's anchors of the headings of a markdown file (repeats get -1, -2, ...)."""
    seen: dict[str, int] = {}
    result = set()
    for title in HEADING.findall(FENCE.sub('', path.read_text(encoding='utf-8'))):
        slug = re.sub(r'[^\w\- ]', '', title.replace('`', '').strip().lower()).replace(' ', '-')
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        result.add(slug if count == 0 else f'{slug}-{count}')
    return result


def relative_links(path: Path) -> list[str]:
    links = [a or b for a, b in LINK.findall(prose(path.read_text(encoding='utf-8')))]
    return [link for link in links if not re.match(r'^[a-z][a-z0-9+.-]*:', link)]


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    broken = []
    for link in relative_links(page):
        target, _, anchor = link.partition('#')
        file = (page.parent / target).resolve() if target else page
        if not file.exists():
            broken.append(f'{link}: no such file')
        elif anchor and file.suffix == '.md' and anchor not in slugs(file):
            broken.append(f'{link}: no heading #{anchor} in {file.relative_to(ROOT)}')
    assert not broken, f'{page.relative_to(ROOT)}: ' + '; '.join(broken)


def test_every_docs_page_is_linked_from_the_readme() -> None:
    readme = ROOT / 'README.md'
    linked = {(ROOT / link.partition('#')[0]).resolve() for link in relative_links(readme)}
    missing = [p.name for p in sorted((ROOT / 'docs').glob('*.md')) if p.resolve() not in linked]
    assert not missing, f'docs pages the README does not link: {missing}'


def test_the_checker_sees_a_broken_link(tmp_path: Path) -> None:
    page = tmp_path / 'page.md'
    page.write_text('# Top\n\n[ok](#top) [bad](missing.md) [no anchor](#nowhere) `[code](x.md)`\n',
                    encoding='utf-8')
    assert relative_links(page) == ['#top', 'missing.md', '#nowhere']
    assert slugs(page) == {'top'}
