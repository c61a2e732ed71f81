"""The live 3D view of a session's rig (viser), reached only through the app."""
