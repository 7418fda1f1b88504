"""A contact sheet of synthetic sets."""

from __future__ import annotations

import math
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
    import cv2

    from facegen.io import load_image

    ch = int(round(cell * 1.25))
    blocks = []
    for title, folder in folders.items():
        pngs = [p for p in sorted(Path(folder).glob("*.png")) if not p.stem.endswith("_mask")
                and p.with_suffix(".json").exists()]
        rows = max(1, math.ceil(len(pngs) / cols))
        head = 28 if label else 0
        block = np.full((head + rows * (ch + 4), cols * (cell + 4), 3), 255, np.uint8)
        if label:
            cv2.putText(block, title, (6, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2,
                        cv2.LINE_AA)
        for i, png in enumerate(pngs):
            img = load_image(png)
            thumb = cv2.resize(img, (cell, ch), interpolation=cv2.INTER_AREA)
            if label:
                cv2.putText(thumb, png.stem.split("_")[-1], (3, ch - 5),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
            r, c = divmod(i, cols)
            y, x = head + r * (ch + 4) + 2, c * (cell + 4) + 2
            block[y:y + ch, x:x + cell] = thumb
        blocks.append(block)
    width = max(b.shape[1] for b in blocks)
    blocks = [np.pad(b, ((0, 0), (0, width - b.shape[1]), (0, 0)), constant_values=255)
              for b in blocks]
    return np.concatenate(blocks, axis=0)
