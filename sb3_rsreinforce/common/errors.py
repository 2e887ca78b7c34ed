"""The one error of the exponential criterion: a weight (or a critic's gradient) that float32 cannot hold."""

import numpy as np

FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest float32: the policies' and critics' dtype."""


class ExponentialWeightError(FloatingPointError):
    """
    An exponential of the criterion cannot be represented in float32: RSReinforce's weights of a batch (overflow or
    total underflow), a critic's ``exp(beta u)``, or a gradient whose square overflows. Every member raises it, with
    the value and the remedy, instead of training on an infinity or a NaN.
    """
