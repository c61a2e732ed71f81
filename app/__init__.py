"""The DynoLab web server.

``sim`` is imported first: it sets BLAS to one thread before numpy loads (why, in sim/__init__).
"""

import sim  # noqa: F401
