"""The paper's organ triangulations as named triangles (Figures 4b, 6, 9), with ours
(the nose and cheeks) beside them.

Every triangle is a triple of point *names*, so that a mesh can be drawn, inspected and
tested. Coordinates are ``(x, y)`` floats (``points_xy``), x to the right, y down.
"""

from __future__ import annotations

# --------------------------------------------------------------------------------------------
# Named triangles


def _side(s: str) -> list[tuple[str, str, str]]:
    """The eye/brow triangles of one side (Figure 6 with the Figure 9 eyelid triangulation)."""
    b, e = f"brow_{s}_", f"eye_{s}_"
    return [
        # the brow, wrapped by its upper correction points and the brow centre (Table 1);
        # build_meshes may split the quads beside the centre the other way (_brow_diagonals)
        (b + "outer_upper", b + "top", b + "center"),
        (b + "top", b + "inner_upper", b + "center"),
        # above the brow upper point (our addition, see brow_headroom)
        (b + "outer_upper", b + "top_upper", b + "top"),
        (b + "top_upper", b + "inner_upper", b + "top"),
        (b + "outer_upper", b + "center", b + "outer"),
        (b + "inner_upper", b + "inner", b + "center"),
        # the eyelid (Figure 9): brow start/end, eye corner and eye upper point
        (b + "outer", b + "center", e + "top"),
        (b + "center", b + "inner", e + "top"),
        (b + "outer", e + "outer", e + "top"),
        (b + "inner", e + "top", e + "inner"),
        # the eye: split along the corner line, so the white shrinks when the lid closes
        (e + "outer", e + "top", e + "inner"),
        (e + "outer", e + "inner", e + "bottom"),
        # below the eye: nose bridge point and the point below outside the eye (Table 1)
        (e + "outer", e + "bottom", e + "below_outer"),
        (e + "bottom", f"nose_{s}_bridge", e + "below_outer"),
        (e + "bottom", e + "inner", f"nose_{s}_bridge"),
        (b + "outer", e + "outer", e + "below_outer"),
        (b + "inner", e + "inner", f"nose_{s}_bridge"),
    ]


#: The eye and brow mesh: both sides and the strip between the brows (so frowning can pull
#: the brow start points towards each other).
EYE_TRIANGLES: tuple[tuple[str, str, str], ...] = tuple(_side("r") + _side("l") + [
    ("brow_r_inner_upper", "brow_l_inner_upper", "brow_l_inner"),
    ("brow_r_inner_upper", "brow_l_inner", "brow_r_inner"),
    ("brow_r_inner", "brow_l_inner", "nose_l_bridge"),
    ("brow_r_inner", "nose_l_bridge", "nose_r_bridge"),
])

#: The outer boundary of the eye mesh, in order around it.
EYE_BOUNDARY: tuple[str, ...] = (
    "brow_r_outer_upper", "brow_r_top_upper", "brow_r_inner_upper", "brow_l_inner_upper",
    "brow_l_top_upper", "brow_l_outer_upper", "brow_l_outer", "eye_l_below_outer", "nose_l_bridge",
    "nose_r_bridge", "eye_r_below_outer", "brow_r_outer",
)

#: The mouth mesh (Figure 4b): a fan from the mouth centre splits upper and lower lip along
#: the lip line; nose centre and wings above, the Table 1 mouth points below.
MOUTH_TRIANGLES: tuple[tuple[str, str, str], ...] = (
    ("mouth_center", "mouth_r_corner", "mouth_r_upper"),
    ("mouth_center", "mouth_r_upper", "mouth_top"),
    ("mouth_center", "mouth_top", "mouth_l_upper"),
    ("mouth_center", "mouth_l_upper", "mouth_l_corner"),
    ("mouth_center", "mouth_l_corner", "mouth_l_lower"),
    ("mouth_center", "mouth_l_lower", "mouth_bottom"),
    ("mouth_center", "mouth_bottom", "mouth_r_lower"),
    ("mouth_center", "mouth_r_lower", "mouth_r_corner"),
    ("nose_r_wing", "mouth_r_corner", "mouth_r_upper"),
    ("nose_r_wing", "mouth_r_upper", "mouth_top"),
    ("nose_r_wing", "mouth_top", "nose_center"),
    ("nose_center", "mouth_top", "nose_l_wing"),
    ("nose_l_wing", "mouth_top", "mouth_l_upper"),
    ("nose_l_wing", "mouth_l_upper", "mouth_l_corner"),
    ("mouth_r_below", "mouth_r_corner", "mouth_r_lower"),
    ("mouth_r_below", "mouth_r_lower", "mouth_bottom"),
    ("mouth_r_below", "mouth_bottom", "mouth_l_below"),
    ("mouth_l_below", "mouth_bottom", "mouth_l_lower"),
    ("mouth_l_below", "mouth_l_lower", "mouth_l_corner"),
)

#: The outer boundary of the mouth mesh. The corners are on it (not inside the paper's
#: wing-to-lower-point triangles), so that they can move out towards the anchor ring.
MOUTH_BOUNDARY: tuple[str, ...] = (
    "nose_r_wing", "nose_center", "nose_l_wing", "mouth_l_corner", "mouth_l_below",
    "mouth_r_below", "mouth_r_corner",
)

#: Between the eye and the mouth meshes (our addition): the nose, from the bridge points to
#: the wings and the nose centre, and the cheeks from the points below outside the eyes to
#: the mouth corners. It joins the organ meshes into one, so that one anchor ring wraps the
#: whole face and no seam runs between the eyes' and the mouth's surroundings.
NOSE_TRIANGLES: tuple[tuple[str, str, str], ...] = (
    ("eye_r_below_outer", "nose_r_bridge", "nose_r_wing"),
    ("nose_r_bridge", "nose_center", "nose_r_wing"),
    ("nose_r_bridge", "nose_l_bridge", "nose_center"),
    ("nose_l_bridge", "nose_l_wing", "nose_center"),
    ("eye_l_below_outer", "nose_l_wing", "nose_l_bridge"),
    ("eye_r_below_outer", "nose_r_wing", "mouth_r_corner"),
    ("eye_l_below_outer", "mouth_l_corner", "nose_l_wing"),
    # the cheeks, out to a fixed point beside each mouth corner (see cheek_reach)
    ("eye_r_below_outer", "mouth_r_corner", "mouth_r_cheek"),
    ("mouth_r_cheek", "mouth_r_corner", "mouth_r_below"),
    ("eye_l_below_outer", "mouth_l_cheek", "mouth_l_corner"),
    ("mouth_l_cheek", "mouth_l_below", "mouth_l_corner"),
)

#: The outer boundary of the joined face mesh.
FACE_BOUNDARY: tuple[str, ...] = EYE_BOUNDARY[:7] + (
    "eye_l_below_outer", "mouth_l_cheek", "mouth_l_below", "mouth_r_below", "mouth_r_cheek",
    "eye_r_below_outer", "brow_r_outer")

ORGANS = {"face": (EYE_TRIANGLES + NOSE_TRIANGLES + MOUTH_TRIANGLES, FACE_BOUNDARY),
           "eyes": (EYE_TRIANGLES, EYE_BOUNDARY), "mouth": (MOUTH_TRIANGLES, MOUTH_BOUNDARY)}


