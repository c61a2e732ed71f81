// The student's own rig for one lab, beside its sheet: run / stop / reset,
// Record / Stop recording (a lab session records from its start), the live plots, the settings form (the sheet's fixed settings shown but
// not editable) and the session's recordings. The same parts as the bench
// (controls.js, plots.js, stream.js), one session.

import { describe, get, patch } from "./api.js";
import { SettingsForm } from "./controls.js";
import { connectionBanner, el, showMessage } from "./page.js";
import { LivePlots } from "./plots.js";
import { RecordToggle } from "./record.js";
import { flatten, groupsFor } from "./schema.js";
import { SampleStream } from "./stream.js";


export class RigPanel {
  /** `parts`: {status, run, stop, reset, record, recordState, apply, form, plots, recordings}; `fixed`: the sheet's
   * paths; `own`: its randomised ones; `recordNote`: why this session records, said beside Record. */
  constructor(parts, rigInfo, session, fixed, uPlot, own = [], recordNote = "") {
    this.parts = parts;
    this.rigInfo = rigInfo;
    this.session = session;
    this.samples = session.samples;
    this.sessions = [];
    this.onRecordings = () => {};
    /** Set by the lab page when a task grades a recording window: `(sessionId) => …`. */
    this.onSubmitWindow = null;
    /** Called with the session after each change of its setup (an edit in the form, a task's run put on it). */
    this.onSetup = () => {};
    this.form = new SettingsForm(parts.form, groupsFor(rigInfo), rigInfo.rig, () => {}, {
      idPrefix: "rig", fixed, own, apply: { session: () => this.session.id, status: parts.apply,
        onApplied: (s, keys) => this.applied(s, keys), onError: (message) => showMessage(message) } });
    this.form.onInvalid = (msg) => showMessage(msg);
    this.form.load(flatten(session.setup));
    if (uPlot) {
      this.plots = new LivePlots(parts.plots, uPlot, { [rigInfo.rig]: rigInfo });
      this.plots.configure(session.rig, session.unmeasured ?? []);
      this.plots.setWindow(10);
      this.plots.reset(session.sample_period_s);
      this.plots.loop = session.setup.controller?.loop ?? "velocity";
      if (this.form.values["rig.loadcell.arm_m"] !== undefined) this.plots.loadcellArmM = this.form.values["rig.loadcell.arm_m"];
    } else {
      parts.plots.replaceChildren(el("p", { class: "plot-error", text: "The plots cannot be drawn: uPlot is not " +
        "installed on the server (run `npm ci`). The rig still runs and records." }));
    }
    parts.run.onclick = () => this.act("run");
    parts.stop.onclick = () => this.act("stop");
    parts.reset.onclick = () => this.act("reset");
    this.record = parts.record ? new RecordToggle(parts.record, parts.recordState, {
      session: () => this.session, note: recordNote,
      onChange: (s) => {
        this.session = s;
        this.refreshRecordings().catch(() => {});
      } }) : null;
    this.renderStatus(session);
    this.open();
  }

  /** The settings in force, by path (SI). */
  values() {
    return { ...this.form.values };
  }

  open() {
    this.stream?.close();
    const dt = this.session.sample_period_s;
    const from = Math.max(0, this.samples - Math.ceil(10 / dt));
    const columns = this.plots ? this.plots.columns().filter((c) => this.session.columns.includes(c)) : ["t"];
    this.stream = new SampleStream(this.session.id, columns, {
      samples: (start, data, gap) => {
        this.plots?.add(start, data, gap);
        this.samples = start + (data.t ? data.t.length : 0);
      },
      status: (frame) => {
        this.session.status = frame.status;
        this.renderStatus({ ...this.session, ...frame });
      },
      error: (message) => showMessage(message),
      connection: async (up) => {
        connectionBanner(up);
        if (!up) return this.renderStatus({ ...this.session, status: "unknown", message: "no connection to the server" });
        try {
          this.session = await get(`/sessions/${encodeURIComponent(this.session.id)}`);
          this.renderStatus(this.session);
        } catch (error) {
          showMessage(describe(error));
        }
        return undefined;
      },
    }, from);
  }

  renderStatus(session) {
    const b = el("span", { class: "state", text: session.status ?? "unknown" });
    this.parts.status.replaceChildren("Rig ", b, session.message ? ` — ${session.message}` : "");
    const running = session.status === "running";
    this.parts.run.disabled = running;
    this.parts.stop.disabled = !running;
    this.record?.show(session);
  }

  applied(session, keys) {
    this.session = session;
    if (keys.includes("rig.sample_period_s")) this.plots?.reset(this.session.sample_period_s);
    if (this.plots) this.plots.loop = this.session.setup.controller?.loop ?? "velocity";
    this.renderStatus(this.session);
    this.onSetup(session);
  }

  /**
   * Put `changes` (by path, SI) on the rig and start it again from rest, as the grader runs a task: the form
   * and the plots show it, over `windowS` seconds (the task's run). The server refuses what the lab locks.
   */
  async applySetup(changes, windowS) {
    this.session = await patch(`/sessions/${encodeURIComponent(this.session.id)}`, { setup: changes, action: "reset" });
    this.form.load(flatten(this.session.setup));
    if (this.plots && windowS) this.plots.setWindow(windowS);
    this.plots?.reset(this.session.sample_period_s);
    this.applied(this.session, Object.keys(changes));
    return this.session;
  }

  async act(action) {
    try {
      this.session = await patch(`/sessions/${encodeURIComponent(this.session.id)}`, { action });
      if (action === "reset") {
        this.plots?.reset(this.session.sample_period_s);
        showMessage("Reset: the rig is at rest at t = 0 (the recording goes on).", "info");
      }
      this.renderStatus(this.session);
      await this.refreshRecordings();
    } catch (error) {
      showMessage(describe(error));
    }
  }

  /** The student's own sessions (their recordings), this lab's first. */
  async refreshRecordings() {
    const all = (await get("/sessions")).data;
    const mine = all.filter((s) => s.owner?.id === this.session.owner?.id);
    mine.sort((a, b) => (b.id === this.session.id) - (a.id === this.session.id));
    const here = mine.find((s) => s.id === this.session.id);
    if (here) here.samples = Math.max(here.samples, this.samples);
    if (here) this.session = { ...this.session, recording: here.recording, recorded_samples: here.recorded_samples };
    this.sessions = mine;
    if (this.record) this.record.show(this.session, await get("/storage"));
    this.parts.recordings.replaceChildren(...mine.map((s) => el("li", { class: s.id === this.session.id ? "current" : undefined },
      el("span", { text: `${s.name || s.id.slice(0, 6)}${s.lab ? "" : " (bench)"} · ${s.recorded_samples
        ? `${(s.recorded_samples * s.sample_period_s).toFixed(1)} s recorded` : "nothing recorded"}` }),
      this.onSubmitWindow && s.lab === this.session.lab
        ? el("button", { type: "button", class: "quiet submit-window", text: "submit a window…",
          title: "Choose this recording in the task that grades a recording window",
          onclick: () => this.onSubmitWindow(s.id) }) : null,
      el("a", { href: `/api/v1/sessions/${encodeURIComponent(s.id)}/recording.csv`, download: "", text: "CSV" }))));
    this.onRecordings(mine);
    return mine;
  }

  close() {
    this.stream?.close();
  }
}
