"""Registered hardware rigs and their booking queue (the database side; the board link is app.live.hardware)."""
