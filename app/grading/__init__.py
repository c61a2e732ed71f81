"""Labs on the server: sheets in the database, submissions, the grading queue and its workers.

:mod:`.jobs` holds the one job both queues run (``grade_submission``);
:mod:`.embedded` the server's own worker processes; :mod:`.pq` the
Procrastinate queue for `dynolab worker`; :mod:`.backend` picks one.
"""

from .backend import Grading
from .jobs import grade_submission

__all__ = ["Grading", "grade_submission"]
