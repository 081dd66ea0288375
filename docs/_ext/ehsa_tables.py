"""Sphinx extension: tables that fit the page's width.

A long name in code in a table (a test function, a dotted key) is marked ``long-name``,
and the style sheet (``_static/ehsa.css``) lets it break where it must, so that the
table fits the page and no column of it is cut off behind a scroll bar; short names and
words stay whole.
"""

from docutils import nodes
from sphinx.transforms.post_transforms import SphinxPostTransform

#: A name in code longer than this, in a table, may break anywhere.
LONG_NAME = 16


class LongNamesInTables(SphinxPostTransform):
    """Mark the names in code longer than :data:`LONG_NAME` in every table."""

    default_priority = 800

    def run(self, **kwargs) -> None:
        for table in self.document.findall(nodes.table):
            for literal in table.findall(nodes.literal):
                if len(literal.astext()) > LONG_NAME:
                    literal["classes"].append("long-name")


def setup(app):
    app.add_post_transform(LongNamesInTables)
    app.add_css_file("ehsa.css")
    return {"parallel_read_safe": True, "parallel_write_safe": True}
