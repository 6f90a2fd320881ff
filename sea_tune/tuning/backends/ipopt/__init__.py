"""The NLP backend (CasADi + IPOPT) as a package.

* :mod:`.terms`, :mod:`.sampled_terms`: each model's constraint quantities on CasADi symbols, one interface;
* :mod:`.nlp`: the NLP builder, one small function per kind of row;
* :mod:`.cache`: the :class:`NLPCache` a caller owns (a sweep's points share one NLP);
* :mod:`.settings`: the frozen :class:`IpoptSettings`;
* :mod:`.backend`: the session across rounds, and the registry's :class:`IpoptNLP`.

casadi is imported inside the functions that build or solve, not here.
"""

from .backend import IpoptNLP
from .cache import THREAD_CACHES, NLPCache, structure_key
from .nlp import IPOPT_STATUS, TunerNLP
from .settings import IpoptSettings

__all__ = ["IPOPT_STATUS", "THREAD_CACHES", "IpoptNLP", "IpoptSettings", "NLPCache", "TunerNLP", "structure_key"]
