"""The deformation: the paper's sections 2.4 and 3.2, from feature points to a new expression.

- :mod:`~facegen.deformation.mesh` -- the organ triangles (Figures 4b, 6, 9) with Table 1's
  correction points, the face frame, the piecewise-affine transform (Eq. 11 and the (t, s)
  mapping) and the smooth Clough-Tocher one (ours);
- :mod:`~facegen.deformation.warp` -- backward sampling with the bicubic kernel (Eq. 12-13);
- :mod:`~facegen.deformation.expressions` -- the moves of Tables 2-5 and the presets;
- :mod:`~facegen.deformation.generate` -- ``generate``: points + expression -> image;
- :mod:`~facegen.deformation.transfer` -- the Conclusions' region transfer;
- :mod:`~facegen.deformation.explain` -- one output pixel, redone step by step.
"""

from facegen.deformation.expressions import EXPRESSIONS, Expression
from facegen.deformation.generate import GenerateResult, generate
from facegen.deformation.transfer import TransferResult, transfer

__all__ = ["EXPRESSIONS", "Expression", "GenerateResult", "TransferResult", "generate",
           "transfer"]
