// The session's live sample stream: a WebSocket that resumes from the next
// index after a drop, and hands frames to the page.

import { describeClose, socketUrl } from "./api.js";

export class SampleStream {
  /**
   * `columns`: the ones wanted (all if empty); `handlers.samples(start, data, gap)`, `handlers.status(frame)`, `handlers.error(message)`.
   * `from` is the first sample index wanted (0: the whole recording so far).
   */
  constructor(sessionId, columns, handlers, from = 0) {
    this.sessionId = sessionId;
    this.columns = columns;
    this.handlers = handlers;
    this.next = from;
    this.closed = false;
    this.retryMs = 500;
    this.open();
  }

  open() {
    const query = new URLSearchParams({ from: String(this.next) });
    if (this.columns.length) query.set("columns", this.columns.join(","));
    const ws = new WebSocket(socketUrl(`/sessions/${encodeURIComponent(this.sessionId)}/stream?${query}`));
    this.ws = ws;
    ws.onopen = () => { this.retryMs = 500; };
    ws.onmessage = (event) => this.receive(event.data);
    ws.onclose = (event) => {
      if (this.closed) return;
      const refusal = describeClose(event);
      if (refusal) {
        this.handlers.error?.(refusal);
        if (event.code === 4401 || event.code === 4403 || event.code === 4404) return;
      }
      setTimeout(() => { if (!this.closed) this.open(); }, this.retryMs);
      this.retryMs = Math.min(this.retryMs * 2, 8000);
    };
  }

  receive(raw) {
    let frame;
    try {
      frame = JSON.parse(raw);
    } catch {
      return;
    }
    if (frame.type === "samples") {
      const data = frame.data || {};
      const n = data.t ? data.t.length : 0;
      this.next = frame.start + n;
      this.handlers.samples?.(frame.start, data, frame.gap || 0);
    } else if (frame.type === "status") {
      this.handlers.status?.(frame);
    } else if (frame.type === "error") {
      this.handlers.error?.(frame.message || "The stream reported an error.");
    }
  }

  close() {
    this.closed = true;
    this.ws?.close();
  }
}
