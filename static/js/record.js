// Record / Stop recording, on the bench and on the lab page's rig: the rig plots and streams either way;
// only while Record is on does it write its samples to the server's disk, against the student's quota.
// Beside the button, what recording costs: its rate and the minutes of quota that leaves.

import { describe, patch } from "./api.js";
import { showMessage } from "./page.js";

/** "104 kB/s", "1.0 MB/s" (SI, as the server's sizes). */
export const rate = (bps) => (bps >= 1e6 ? `${(bps / 1e6).toFixed(1)} MB/s` : `${(bps / 1e3).toFixed(0)} kB/s`);

/** "5 h 12 min", "48 min", "under 1 min". */
export function minutes(m) {
  if (m < 1) return "under 1 min";
  if (m < 60) return `${Math.floor(m)} min`;
  return `${Math.floor(m / 60)} h ${String(Math.floor(m % 60)).padStart(2, "0")} min`;
}

export class RecordToggle {
  /** `onChange(session)`: the session as the PATCH answered. `note`: said first on the line (a lab's why). */
  constructor(button, line, { session, onChange = () => {}, note = "" }) {
    this.button = button;
    this.line = line;
    this.session = session;
    this.onChange = onChange;
    this.note = note;
    this.storage = null;
    button.addEventListener("click", () => this.toggle());
  }

  async toggle() {
    const s = this.session();
    if (!s) return;
    try {
      const session = await patch(`/sessions/${encodeURIComponent(s.id)}`, { recording: !s.recording });
      this.onChange(session);
      this.show(session, this.storage);
      showMessage(session.recording
        ? `Recording: the samples from now on are kept (${rate(session.recording_bytes_per_s)} of your storage).`
        : "Recording stopped: what was recorded is kept; the plots go on.", "info");
    } catch (error) {
      showMessage(describe(error));
    }
  }

  /** The button and the line for `session` (null: none) and GET /storage's answer (null: not known yet). */
  show(session, storage = this.storage) {
    this.storage = storage;
    const on = Boolean(session?.recording);
    this.button.disabled = !session;
    this.button.textContent = on ? "■ Stop recording" : "● Record";
    this.button.setAttribute("aria-pressed", String(on));
    this.button.classList.toggle("on", on);
    if (!session) {
      this.line.textContent = "";
      return;
    }
    const bps = session.recording_bytes_per_s;
    const quota = storage?.quota_bytes;
    const left = quota ? Math.max(0, quota - storage.used_bytes) : null;
    let text;
    if (on) {
      // The server's figure counts every rig of yours that records; without a quota there is no limit to say.
      const m = storage?.minutes_left ?? (left !== null ? left / bps / 60 : null);
      text = `Recording to disk at ${rate(bps)}` + (m !== null ? ` — ${minutes(m)} left of your storage at this rate.`
        : ".");
      if (session.status !== "running") text = `Record is on: ${rate(bps)} while the rig runs` +
        (left !== null ? ` (${minutes(left / bps / 60)} of your storage).` : ".");
    } else {
      text = `Not recording: plots only, nothing kept. Record takes ${rate(bps)}` +
        (left !== null ? ` (${minutes(left / bps / 60)} of your storage left at that rate).` : ".");
    }
    this.line.textContent = this.note ? `${this.note} ${text}` : text;
    this.line.classList.toggle("on", on);
  }
}
