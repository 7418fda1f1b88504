"""Organ meshes (Figures 4b, 6, 9 of the paper) and the transforms over them.

- :mod:`~facegen.deformation.mesh.triangles` -- the named triangles of each organ;
- :mod:`~facegen.deformation.mesh.frame` -- the face's own frame and outline (ours);
- :mod:`~facegen.deformation.mesh.transform` -- the piecewise-affine transform (Eq. 11, the
  (t, s) mapping of section 2.4);
- :mod:`~facegen.deformation.mesh.build` -- organ meshes from points, with Table 1's
  correction points and the anchor ring (ours; ``docs/design/mesh.md`` says why);
- :mod:`~facegen.deformation.mesh.smooth` -- the C1 Clough-Tocher transform (ours) and the
  crease measure.
"""

from facegen.deformation.mesh.build import (
    build_meshes,
    frame_corrections,
    mouth_fixed_points,
)
from facegen.deformation.mesh.frame import (
    CONTOUR_EXPONENT,
    CONTOUR_RAISE,
    contour_half_width,
    contour_radius,
    face_contour,
    face_frame,
    jaw_contour,
)
from facegen.deformation.mesh.smooth import (
    CT_ORDINATES,
    SmoothTransform,
    clough_tocher_basis,
    clough_tocher_coefficients,
    clough_tocher_eval,
    crease,
    vertex_gradients,
)
from facegen.deformation.mesh.transform import (
    MAX_COORDINATE,
    MeshTransform,
    OrganMesh,
    barycentric,
    signed_areas,
)
from facegen.deformation.mesh.triangles import (
    EYE_BOUNDARY,
    EYE_TRIANGLES,
    FACE_BOUNDARY,
    MOUTH_BOUNDARY,
    MOUTH_TRIANGLES,
    NOSE_TRIANGLES,
    ORGANS,
)

__all__ = [
    "CONTOUR_EXPONENT",
    "CONTOUR_RAISE",
    "CT_ORDINATES",
    "EYE_BOUNDARY",
    "EYE_TRIANGLES",
    "FACE_BOUNDARY",
    "MAX_COORDINATE",
    "MOUTH_BOUNDARY",
    "MOUTH_TRIANGLES",
    "MeshTransform",
    "NOSE_TRIANGLES",
    "ORGANS",
    "OrganMesh",
    "SmoothTransform",
    "barycentric",
    "build_meshes",
    "clough_tocher_coefficients",
    "clough_tocher_basis",
    "clough_tocher_eval",
    "contour_half_width",
    "contour_radius",
    "crease",
    "face_contour",
    "jaw_contour",
    "face_frame",
    "frame_corrections",
    "mouth_fixed_points",
    "signed_areas",
    "vertex_gradients",
]
