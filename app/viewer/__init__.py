"""The live 3D view of a session's rig (viser), reached only through the app.

One viser server per watched session (all in one child process, the viewer
host, off the app's GIL), bound to ``127.0.0.1`` on a port the OS
picks, its share tunnel disabled; the app serves viser's client page at
``/sessions/{id}/view/`` and relays its WebSocket after the owner check.
"""

from .host import disable_share_url, start_server
from .hub import Viewer, ViewerHub
from .proxy import SUBPROTOCOL, client_html, pipe
from .scene import ARM_EXAGGERATION, RigScene, SceneOptions

__all__ = [
    "ARM_EXAGGERATION",
    "SUBPROTOCOL",
    "RigScene",
    "SceneOptions",
    "Viewer",
    "ViewerHub",
    "client_html",
    "disable_share_url",
    "pipe",
    "start_server",
]
