"""smoothjax: approximate Gaussian smoothing of JAX programs by mean-variance propagation.

`smooth(f, sigma)` returns an approximation of x -> E[f(x + sigma Z)] built by re-interpreting
f's jaxpr with a (mean, variance) rule per primitive (Yang & Barnes, Eurographics 2018).
"""

from importlib.metadata import PackageNotFoundError, version as _version

from ._api import calibrate as calibrate
from ._api import fingerprint as fingerprint
from ._api import nodes as nodes
from ._api import smooth as smooth
from ._api import smooth_moments as smooth_moments
from ._api import unsmoothed as unsmoothed
from ._cost import NodeCosts as NodeCosts
from ._cost import node_costs as node_costs
from ._custom import custom_smooth as custom_smooth
from ._errors import IntegerSmoothingError as IntegerSmoothingError
from ._errors import PolicyMismatchError as PolicyMismatchError
from ._errors import SmoothingError as SmoothingError
from ._errors import UnsupportedPrimitiveError as UnsupportedPrimitiveError
from ._interpreter import NodeInfo as NodeInfo
from ._policy import CORRELATIONS as CORRELATIONS
from ._policy import FAMILIES as FAMILIES
from ._policy import SAMPLE_COUNTS as SAMPLE_COUNTS
from ._policy import Policy as Policy
from ._registry import supported_primitives as supported_primitives
from ._values import Moments as Moments
from ._xla import LOOP_EMITTERS as LOOP_EMITTERS
from ._xla import compiler_options_supported as compiler_options_supported
from ._xla import enable_multi_output_fusion as enable_multi_output_fusion

try:
    __version__ = _version("smoothjax")
except PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0"
