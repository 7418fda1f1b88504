"""facegen: new facial expressions from one neutral photo by triangular deformation.

An implementation of Sheu, Hsieh & Shou (2014), "Automatic Generation of Facial Expression
Using Triangular Geometric Deformation", with every stage callable and inspectable::

    import facegen
    img = facegen.load_image("face.jpg")
    a = facegen.analyze(img)                       # skin, face region, maps, feature points
    r = facegen.generate(img, a.points, expression="happy", intensity=0.8)
    facegen.save_image("happy.png", r.image)

``import facegen`` loads numpy, OpenCV and the core; the synthetic-face and evaluation modules
load on first use, and the workbench (Streamlit) is never imported by the library.
"""

from __future__ import annotations

import importlib
import logging
from typing import Any

from facegen.analysis.candidates import FaceCandidate, find_faces
from facegen.analysis.pipeline import analyze, run_stage, start
from facegen.analysis.records import STAGES, Analysis, FaceRegion, TraceStep
from facegen.deformation.expressions import EXPRESSIONS, Expression
from facegen.deformation.generate import GenerateResult, generate
from facegen.deformation.transfer import TransferResult, transfer
from facegen.errors import (
    FaceGenError,
    FaceNotFoundError,
    FeatureNotFoundError,
    InvalidImageError,
    InvalidParamsError,
    MeshError,
)
from facegen.io import ImageInfo, is_grayscale, load_image, save_image
from facegen.params import (
    DEFAULT_MODE,
    MODES,
    BrowParams,
    CleanupParams,
    DetectParams,
    EyeParams,
    FaceRegionParams,
    MouthParams,
    NoseParams,
    Params,
    PointsParams,
    SkinParams,
    WarpParams,
    WorkParams,
    params_for_mode,
)
from facegen.points import (
    CORRECTION_POINTS,
    LOCATED_POINTS,
    POINT_SPECS,
    FeaturePoints,
    PointMeta,
    correction_points,
    read_points,
    write_points,
)
from facegen.tools.tune import TuneResult, tune

__version__ = "0.1.0"

# what the library says goes to this logger; it prints nothing unless the application (or
# the `facegen` command) gives it a handler
logging.getLogger("facegen").addHandler(logging.NullHandler())

# name -> module that defines it, imported on first access
_LAZY = {
    "default_face": "facegen.data",
    "synthetic": "facegen.tools.synthetic",
    "evaluate": "facegen.tools.evaluate",
    "draw": "facegen.draw",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'facegen' has no attribute {name!r}")
    mod = importlib.import_module(module)
    value = mod if module.rsplit(".", 1)[-1] == name else getattr(mod, name)
    globals()[name] = value
    return value


__all__ = [
    "CORRECTION_POINTS",
    "EXPRESSIONS",
    "LOCATED_POINTS",
    "DEFAULT_MODE",
    "MODES",
    "POINT_SPECS",
    "STAGES",
    "Analysis",
    "BrowParams",
    "CleanupParams",
    "DetectParams",
    "Expression",
    "EyeParams",
    "FaceCandidate",
    "FaceGenError",
    "FaceNotFoundError",
    "FaceRegion",
    "FaceRegionParams",
    "FeatureNotFoundError",
    "FeaturePoints",
    "GenerateResult",
    "ImageInfo",
    "InvalidImageError",
    "InvalidParamsError",
    "MeshError",
    "MouthParams",
    "NoseParams",
    "Params",
    "PointMeta",
    "PointsParams",
    "SkinParams",
    "TraceStep",
    "TransferResult",
    "TuneResult",
    "WarpParams",
    "WorkParams",
    "__version__",
    "analyze",
    "correction_points",
    "default_face",
    "find_faces",
    "generate",
    "is_grayscale",
    "load_image",
    "params_for_mode",
    "read_points",
    "run_stage",
    "save_image",
    "start",
    "transfer",
    "tune",
    "write_points",
]
