"""ffjax.predict: predictors behind one interface, all returning a ``Prediction``."""
from ._prediction import Prediction

__all__ = ["Prediction"]
