"""The toy method of docs/adding-a-method.md, as a module a sweep's workers import (``XDIM_METHODS=toy_method``)."""

from xdimlib.imitation.methods import SharedExtractor, register


@register
class Fingertip(SharedExtractor):
    """f_η sees only the fingertip's x and y (it is told where they are)."""

    name, label, paper, setting = "fingertip", "{head}+fingertip", False, "told"

    def select(self, x, agent):  # agent is "se", "sa" or "ta"
        return x[..., self.layout(agent).fingertip[:2]]

    def input_names(self):
        return ["x_f", "y_f"]
