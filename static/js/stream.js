// The session's live sample stream: a WebSocket that resumes from the next
// index after a drop, and hands frames to the page. It also says when the
// server is gone (the socket closed, or a running rig sent nothing for
// SILENT_MS) and when it is back, so the page never shows a frozen plot as live.

import { describeClose, socketUrl } from "./api.js";

/** A running rig sends frames many times a second: this long without one, the server is taken as lost. */
const SILENT_MS = 1500;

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
    this.lost = false;
    this.running = false;
    this.lastFrame = Date.now();
    this.watchdog = setInterval(() => {
      if (!this.closed && !this.lost && this.running && Date.now() - this.lastFrame > SILENT_MS) {
        this.setLost(true);
        this.ws?.close();  // and open again: a server that answers gets a fresh socket
      }
    }, 250);
    this.open();
  }

  setLost(lost) {
    if (lost === this.lost) return;
    this.lost = lost;
    this.handlers.connection?.(!lost);
  }

  open() {
    const query = new URLSearchParams({ from: String(this.next) });
    if (this.columns.length) query.set("columns", this.columns.join(","));
    const ws = new WebSocket(socketUrl(`/sessions/${encodeURIComponent(this.sessionId)}/stream?${query}`));
    this.ws = ws;
    ws.onopen = () => { this.retryMs = 500; this.lastFrame = Date.now(); this.setLost(false); };
    ws.onmessage = (event) => { this.lastFrame = Date.now(); this.receive(event.data); };
    ws.onclose = (event) => {
      if (this.closed) return;
      const refusal = describeClose(event);
      if (refusal) {
        this.handlers.error?.(refusal);
        if (event.code === 4401 || event.code === 4403 || event.code === 4404) return;
      } else if (event.code !== 1000) {
        this.setLost(true);
      }
      setTimeout(() => { if (!this.closed) this.open(); }, this.retryMs);
      this.retryMs = Math.min(this.retryMs * 2, 4000);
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
      this.running = frame.status === "running";
      this.handlers.status?.(frame);
    } else if (frame.type === "error") {
      this.handlers.error?.(frame.message || "The stream reported an error.");
    }
  }

  close() {
    this.closed = true;
    clearInterval(this.watchdog);
    this.ws?.close();
  }
}
