"""Console tables that never cut a number: columns that do not fit the console's width are left
out (the rightmost first, named in the caption) rather than squeezed into ``-1359…``."""

from __future__ import annotations

from collections.abc import Sequence


def fitted_table(console, title: str, headers: Sequence[str], rows: Sequence[Sequence[str]],
                 keep: int = 2):
    """A rich ``Table`` of ``rows`` under ``headers`` (the first column left-aligned text, the
    others right-aligned numbers) as wide as fits ``console``; at least ``keep`` columns stay."""
    from rich.measure import Measurement
    from rich.table import Table

    n = len(headers)
    while True:
        table = Table(title=title)
        for j, h in enumerate(headers[:n]):
            table.add_column(h, justify="left" if j == 0 else "right", no_wrap=True)
        for r in rows:
            table.add_row(*r[:n])
        if n < len(headers):
            table.caption = f"left out at this width: {', '.join(headers[n:])}"
        width = Measurement.get(console, console.options.update_width(10**4), table).maximum
        if width <= console.width or n <= keep:
            return table
        n -= 1
