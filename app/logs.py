"""Keep credentials out of the server's logs.

uvicorn logs every request and WebSocket with its query string. A socket
takes no bearer in its URL (it is refused: app.deps.websocket_login), but a
client that sends one anyway, as ``?token=``, ``?tok%65n=`` or ``?TOKEN=``,
must not leave it in the log: this filter masks the value of every key that
names a credential once decoded (app.urlsecrets), and any token-shaped
value. It keeps the record's arguments' shape: uvicorn's access formatter
unpacks them (client, method, path, version, status), so a record whose
arguments were merged into its message would fail to format.
"""

from __future__ import annotations

import logging
import re
from typing import Any

from .urlsecrets import redact_query

# A query string inside a logged line: from "?" to the first space or quote.
_QUERY = re.compile(r"\?([^\s\"']*)")
LOGGERS = ("uvicorn.access", "uvicorn.error")


def redact(value: Any) -> Any:
    if not isinstance(value, str) or "?" not in value:
        return value
    return _QUERY.sub(lambda m: "?" + redact_query(m.group(1)), value)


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
