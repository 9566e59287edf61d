"""tactile_nlp: shape and pose recovery from planar pushing, as a CasADi NLP solved by IPOPT.

Units everywhere (files, APIs, plots): millimetres and radians, unless a name says ``_deg``.
"""

__version__ = "0.1.0"
