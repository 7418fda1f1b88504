"""The analysis: the paper's sections 2.1-2.3 and 3.1, from the photo to the feature points.

The paper's stages, one module each, in its order:

- :mod:`~facegen.analysis.skin` -- skin colour segmentation, Eq. 1-6 (section 2.1);
- :mod:`~facegen.analysis.cleanup` -- noise filtering: morphology, connected components,
  filling (section 2.2);
- :mod:`~facegen.analysis.face_region` -- the face region: width, the 1.1 ellipse, the neck
  cut, the Conclusions' skin-ratio fallback (sections 2.3, 3.1);
- :mod:`~facegen.analysis.features` -- the feature maps (EyeMap Eq. 7, Canny, lip colour
  Eq. 8-9, MouthMap Eq. 10, Sobel) and the eye, brow, mouth and nose rules (section 3.1).

Ours, beside them (the photos people bring): :mod:`~facegen.analysis.candidates` (the
candidate faces of a photo), :mod:`~facegen.analysis.working` (the working resolution) and
:mod:`~facegen.analysis.consistency` (the points against a mean face shape).

:mod:`~facegen.analysis.records` holds the data types and imports no stage;
:mod:`~facegen.analysis.pipeline` runs the stages in order (``analyze``, ``start``,
``run_stage``).
"""

from facegen.analysis.candidates import FaceCandidate, find_faces
from facegen.analysis.pipeline import STAGE_FUNCTIONS, analyze, run_stage, start
from facegen.analysis.records import STAGES, Analysis, FaceRegion, TraceStep, colour_image

__all__ = ["STAGES", "STAGE_FUNCTIONS", "Analysis", "FaceCandidate", "FaceRegion", "TraceStep",
           "analyze", "colour_image", "find_faces", "run_stage", "start"]
