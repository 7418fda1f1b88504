"""Synthetic frontal faces with exact ground truth.

:func:`render_face` draws a neutral frontal face from a seed and returns the image together
with the exact position of every feature point of FEATURE_POINTS.md (located and Table 1
correction points), the face ellipse and the true face mask. Every shape is an implicit
function of *face coordinates* (origin at the centre of the face oval, x to the image right,
y down, one unit = half the width of the face oval); the image is those shapes seen through
one similarity transform (scale, a small roll, a translation), so the points are exact and
rotate with the image.

Geometry, and where each point sits (face units, ``s = +1`` for the subject's left, which is on
the image's right)::

    face oval      x^2 + (y / aspect)^2 <= 1;  face_bottom = (0, aspect)
    eye opening    between the upper and lower lid curves, from the inner to the outer
                   corner; eye_*_inner/outer are the corners, eye_*_top/bottom the lid
                   points at the x midway between the corners
    brow           a band between two curves that meet at both ends; brow_*_inner/outer are
                   the ends, brow_*_top the highest point of its upper edge
    nose           nostrils are tilted ellipses; nose_center = (midpoint of the nostrils' x,
                   lowest nostril y); the wings are the outermost points of the alae; the
                   bridge points lie on the two sides of the nose ridge (where the side
                   shadow starts) at mid-height between the eye line and nose_center
    mouth          upper lip between the Cupid's-bow outline and the lip line, lower lip
                   between the lip line and the lower outline; corners where they meet;
                   mouth_top/bottom on the outlines at the mouth's centre x, mouth_center
                   midway between them, the four mid points on the outlines at the x midway
                   between the centre and the corners

Presets: ``"easy"`` (mid Monk tones 5-7, good light, plain non-skin background, dark or grey
hair above the forehead, no beard, no glasses), ``"hard"`` (the paper's failure cases: very
dark or very light skin, weak or side light, skin-coloured or textured background, hair over
the forehead, beard, glasses, brown/blond hair, larger roll and sizes), ``"all"`` (everything
drawn uniformly). Same seed and overrides give identical pixels.

References
----------
.. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression Using
   Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
.. [2] E. Monk, "Monk Skin Tone Scale", 2019 (the ten tones of ``MONK_TONES``).
"""

from facegen.tools.synthetic.colour import kelvin_gains
from facegen.tools.synthetic.dataset import load_face, load_set, write_face
from facegen.tools.synthetic.params import HAIR_COLORS, MONK_TONES, PRESETS, SynthFace, SynthParams
from facegen.tools.synthetic.renderer import render, render_face
from facegen.tools.synthetic.sampling import sample_params
from facegen.tools.synthetic.sheet import contact_sheet

__all__ = [
    "HAIR_COLORS",
    "MONK_TONES",
    "PRESETS",
    "SynthFace",
    "SynthParams",
    "contact_sheet",
    "kelvin_gains",
    "load_face",
    "load_set",
    "render",
    "render_face",
    "sample_params",
    "write_face",
]
