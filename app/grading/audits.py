"""The lab audit (:mod:`labs.audit`) as the instructor's page asks for it: one at a time, kept by sheet hash.

An audit is CPU-bound for seconds; two instructors opening the same lab get the one already computed,
and no more than one runs at once, so a class's grading is never starved by audits.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import labs
from labs.audit import SheetAudit, audit_sheet

#: Audits kept: a course's few labs at a couple of sizes each.
KEEP = 32
_done: OrderedDict[tuple[str, int, int], SheetAudit] = OrderedDict()
_lock = threading.Lock()


def audit_of(sheet: labs.LabSheet, variants: int, run_variants: int) -> SheetAudit:
    """The audit of ``sheet`` on ``variants`` students (``run_variants`` for tasks that run the rig)."""
    key = (sheet.sha256, variants, run_variants)
    with _lock:
        if key in _done:
            _done.move_to_end(key)
            return _done[key]
        audit = audit_sheet(sheet, variants=variants, run_variants=run_variants)
        _done[key] = audit
        while len(_done) > KEEP:
            _done.popitem(last=False)
        return audit
