"""Feature maps and feature points (paper sections 2.3 and 3.1).

``maps`` holds the maps (EyeMap Eq. 7, Canny, lip colour Eq. 8-9, MouthMap Eq. 10, vertical
Sobel); ``eyes``, ``brows``, ``mouth`` and ``nose`` locate the points with the paper's rules,
each a pipeline stage ``xxx_stage(a)`` of :mod:`facegen.analysis`. Every point carries
``source="rule"`` and the rule that last placed it; ``Analysis.trace`` holds its candidate and
every rule that moved it (or checked and kept it); the search boxes are in ``Analysis.info``
(``eye_band``, ``eye_search_band``, ``brow_r_box``, ``mouth_box``, ``nose_box``...) and the masks
in ``Analysis.maps`` (``eye_mask``, ``brow_mask``, ``mouth_mask``, ``nose_band``).

Departures from the paper, each a named parameter whose docstring says why (the paper's value
is one setting away):

* eyes (``EyeParams``): the pair of EyeMap peaks is searched down to ``max_fraction`` of the
  face length with the band ``band_top .. search_fraction`` (0.15-0.55; paper 0-0.4) as a
  prior, at a 160-px face scale (``search_width``), on the face component's holes
  (``holes_only``) with a soft skin weight, weighted by Hsu's chroma EyeMap (``use_chroma``);
  the sclera is added to the non-skin eye area (``sclera_delta``); rule 1 uses 0.5 (paper 2/3)
  centred on the EyeMap's eye centre; rule 3 uses 4.0 (paper 2.5).
* brows (``BrowParams``): boxes in eye distances, dark = Otsu or ``contrast`` below the box's
  skin, the lowest dark run per column (``first_run``, ``max_thickness``), start/end at the
  mid-thickness (``end_y``; paper "lowest"), the upper point the middle of the highest pixels
  (``top_tie``; paper "nearest the ear"), rule 2 with 1.2 eye widths (paper 1).
* mouth (``MouthParams``): the box below the eyes (``box_from_eyes``; paper: the lower half),
  MouthMap hysteresis (``mouthmap_low_threshold``), the other lip joined (``lip_gap``), lip
  colour only near the MouthMap (``lip_reach``), corners followed along the lip line
  (``corner_reach``), the maps reaching below the face box (``maps_below``).
* nose (``NoseParams``): nostril rows below the eye line (``nostril_rows``) and away from the
  mouth (``mouth_clearance``).
* ``face_bottom`` (Table 1's "lower face edge", which the paper does not locate): the chin
  contour below the mouth (``MouthParams.chin = "edge"``), the face ellipse's bottom
  (``"region"``) as the fallback; placed by the mouth stage.
"""

from __future__ import annotations

from facegen.analysis.features.maps import (
    EYEMAP_SE,
    canny_edges,
    eye_map,
    grey_dilate,
    grey_erode,
    lip_color_mask,
    lip_locus_mask,
    lip_rgb_mask,
    maps_stage,
    mouth_eta,
    mouth_map,
    sobel_vertical,
    ycbcr,
)

__all__ = [
    "EYEMAP_SE",
    "canny_edges",
    "eye_map",
    "grey_dilate",
    "grey_erode",
    "lip_color_mask",
    "lip_locus_mask",
    "lip_rgb_mask",
    "maps_stage",
    "mouth_eta",
    "mouth_map",
    "sobel_vertical",
    "ycbcr",
]
