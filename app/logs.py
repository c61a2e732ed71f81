"""Keep bearer tokens out of the server's logs.

uvicorn logs every request and WebSocket with its query string, and scripts
may authenticate a WebSocket with ``?token=``; this filter blanks the token
in the record's arguments, keeping their shape: uvicorn's access formatter
unpacks them (client, method, path, version, status), so a record whose
arguments were merged into its message would fail to format.
"""

from __future__ import annotations

import logging
import re
from typing import Any

_TOKEN = re.compile(r"(token=)[^&\s\"']+")
LOGGERS = ("uvicorn.access", "uvicorn.error")


def redact(value: Any) -> Any:
    return _TOKEN.sub(r"\1***", value) if isinstance(value, str) and "token=" in value else value


class RedactTokens(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {k: redact(v) for k, v in record.args.items()}
        return True


def install() -> None:
    for name in LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactTokens) for f in logger.filters):
            logger.addFilter(RedactTokens())
