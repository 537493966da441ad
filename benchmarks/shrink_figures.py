"""Re-save the figures of docs/records/ as palette PNGs of at most 100 KB each.

A figure is quantized to 256 colours (median cut, no dithering) and written with
zlib's best compression; while the file is still over ``LIMIT`` bytes, the colours
are halved, down to ``MIN_COLORS``.  A palette PNG under ``LIMIT`` is left as it is.
A figure that is still too large is an error naming it.  Needs Pillow (matplotlib depends on it).

    python benchmarks/shrink_figures.py [PNG ...]   # default: docs/records/**/*.png
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from PIL import Image

#: The largest record docs/records/ keeps (tests/test_records.py).
LIMIT = 100_000

#: The fewest colours a figure is quantized to.
MIN_COLORS = 32


def shrunk(path: Path) -> bytes:
    """The PNG bytes of ``path`` with the most colours (256, 128, ...) that fit ``LIMIT``."""
    image = Image.open(path).convert("RGB")
    colors = 256
    while True:
        buf = io.BytesIO()
        image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT,
                       dither=Image.Dither.NONE).save(buf, format="PNG", optimize=True)
        if buf.tell() < LIMIT or colors <= MIN_COLORS:
            return buf.getvalue()
        colors //= 2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = Path(__file__).resolve().parents[1] / "docs" / "records"
    ap.add_argument("pngs", nargs="*", type=Path, default=sorted(root.rglob("*.png")))
    args = ap.parse_args()
    too_large = []
    for path in args.pngs:
        before = path.stat().st_size
        if Image.open(path).mode == "P" and before < LIMIT:  # shrunk already
            continue
        data = shrunk(path)
        if len(data) < before:
            path.write_bytes(data)
        size = min(len(data), before)
        print(f"{path}: {before} -> {size} bytes")
        if size >= LIMIT:
            too_large.append(f"{path} ({size} bytes)")
    if too_large:
        print(f"still {LIMIT} bytes or more at {MIN_COLORS} colours: {', '.join(too_large)}",
              file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
