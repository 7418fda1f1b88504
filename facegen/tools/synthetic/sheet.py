"""A contact sheet of synthetic sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def contact_sheet(folders: dict[str, str | Path], *, cols: int = 10, cell: int = 150,
                  label: bool = True) -> np.ndarray:
    """A picture grid of written faces: one block of rows per folder, ``cell`` px wide
    thumbnails (5:4 portrait), the folder's name over its block.

    Parameters
    ----------
    folders : dict label -> folder of ``facegen synth`` output
    cols : int
        Thumbnails per row.
    cell : int
        Thumbnail width in pixels.
    label : bool
        Write each folder's label and each face's id.

    Returns
    -------
    ndarray, uint8 (H, W, 3)
    """
    from facegen.draw import grid
    from facegen.io import load_image

    blocks = []
    for title, folder in folders.items():
        pngs = [p for p in sorted(Path(folder).glob("*.png")) if not p.stem.endswith("_mask")
                and p.with_suffix(".json").exists()]
        blocks.append(grid([load_image(p) for p in pngs], cols=cols,
                           cell=(cell, int(round(cell * 1.25))),
                           titles=[p.stem.split("_")[-1] for p in pngs] if label else (),
                           header=title if label else None))
    width = max(b.shape[1] for b in blocks)
    blocks = [np.pad(b, ((0, 0), (0, width - b.shape[1]), (0, 0)), constant_values=255)
              for b in blocks]
    return np.concatenate(blocks, axis=0)
