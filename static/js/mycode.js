// "Your own controller" on the bench: the student's code (a class Controller)
// in an editor, "Run on my rig" loads it into a sandbox on the server and runs
// the rig with it from rest; what it printed and why it stopped the rig, if it
// did, are shown under it, the line at fault marked. Only the fractional rig
// has it (the server keeps that rig's plant and steps it with the code).

import { ApiError, del, describe, get, put } from "./api.js";
import { codeEditor, controllerTemplate, faultBlock } from "./codeeditor.js";
import { el } from "./page.js";

const KEY = "dynolab.myController";

export class CodePanel {
  /**
   * `box`: the panel's section; `onChange(session?)`: the bench refreshes the session it shows;
   * `onActive(active)`: whether the student's code drives the rig shown now.
   */
  constructor(box, { onChange = () => {}, onActive = () => {} } = {}) {
    this.box = box;
    this.onChange = onChange;
    this.onActive = onActive;
    this.session = null;
    this.active = false;
    this.note = el("p", { class: "hint", "aria-live": "polite" });
    this.report = el("div", { class: "my-code-report" });
    const body = el("div", { class: "my-code-body" });
    this.editor = codeEditor(body, { id: "my-code-text", value: localStorage.getItem(KEY) ?? controllerTemplate() });
    this.editor.textarea.addEventListener("input", () => localStorage.setItem(KEY, this.editor.value()));
    this.run = el("button", { type: "button", id: "my-code-run", class: "go", text: "Run on my rig",
      onclick: () => this.load() });
    this.builtin = el("button", { type: "button", id: "my-code-builtin", text: "Back to the built-in controller",
      onclick: () => this.unload() });
    this.onBoard = el("p", { class: "hint", id: "my-code-on-board", hidden: "",
      text: "Your own controller (Python) drives a simulated rig only: a hardware rig's board closes its loop " +
        "with the built-in controllers. Choose On: Simulator for a session your code can drive." });
    this.details = el("details", { id: "my-code-details" },
      el("summary", {}, el("strong", { text: "Your own controller (Python)" })),
      el("p", { class: "hint", text: "A class Controller with reset(self, params) and step(self, t, m) returning " +
        "volts; m holds the sensors' readings (m.reference, m.velocity_rad_s, m.angle_rad, m.tach_rad_s, m.force_n). " +
        "It runs in a sandbox on the server, one call per control period, in real time." }),
      body, el("div", { class: "actions" }, this.run, this.builtin), this.note, this.report);
    box.replaceChildren(this.details, this.onBoard);
  }

  /** The bench now shows `session` (null: none). */
  async show(session) {
    this.session = session;
    this.box.hidden = !session || session.rig !== "fractional";
    const onBoard = Boolean(session?.hardware);
    this.details.hidden = onBoard;
    this.onBoard.hidden = !onBoard;
    if (this.box.hidden || onBoard) {
      this.active = false;
      this.onActive(false);
      return;
    }
    await this.refresh();
  }

  /** A status frame of the session shown: a fault of the code's is read back with its reason. */
  status(frame) {
    if (this.active && frame.status === "faulted") this.refresh();
  }

  async refresh() {
    if (!this.session) return;
    const c = await get(`/sessions/${encodeURIComponent(this.session.id)}/controller`);
    this.render(c);
  }

  render(c) {
    this.active = c.active;
    this.onActive(c.active);
    this.builtin.disabled = !c.active;
    this.note.textContent = !c.active ? "The rig's built-in controller drives it."
      : c.fault ? "Your code stopped the rig (below); change it and run again." : "Your code drives this rig.";
    this.report.replaceChildren(...[faultBlock(c.fault, c.output)].filter(Boolean));
    this.editor.markLine(c.fault?.line ?? null);
  }

  async load() {
    if (!this.session) return;
    this.run.disabled = true;
    this.note.textContent = "Loading your code into the sandbox…";
    this.report.replaceChildren();
    this.editor.markLine(null);
    try {
      const c = await put(`/sessions/${encodeURIComponent(this.session.id)}/controller`,
        { code: this.editor.value(), run: true });
      this.render(c);
      await this.onChange();
    } catch (error) {
      // Every sandbox in use (503 sandbox_busy) or the student's own share of them (409 limit): load, not their
      // code's fault; said as a sentence, with when to try again, and no line of theirs marked.
      if (error instanceof ApiError && (error.code === "sandbox_busy" || error.code === "limit")) {
        const when = error.retryAfterS && !/try again/i.test(error.message) ? ` Try again in ${error.retryAfterS} s.` : "";
        this.note.textContent = "Not loaded just now: the rig keeps its controller.";
        const said = el("p", { class: "sandbox-busy", role: "status", text: error.message + when });
        this.report.replaceChildren(said);
        said.scrollIntoView({ block: "nearest" }); // under the editor, in a panel that scrolls: brought into sight
        return;
      }
      // A syntax error, a failing reset(): 422 with the line in the message; a rig that takes no code: 409;
      // no sandbox here: 503.
      const text = error instanceof ApiError ? error.message : describe(error);
      this.note.textContent = "Not loaded: the rig keeps its controller.";
      this.report.replaceChildren(el("pre", { class: "code-trace", text }));
      const line = Number(text.match(/\(line (\d+)\)/)?.[1] ?? text.match(/line (\d+), in/g)?.pop()?.match(/\d+/)?.[0]);
      this.editor.markLine(line || null);
    } finally {
      this.run.disabled = false;
    }
  }

  async unload() {
    if (!this.session) return;
    try {
      await del(`/sessions/${encodeURIComponent(this.session.id)}/controller`);
      await this.refresh();
      await this.onChange();
    } catch (error) {
      this.note.textContent = describe(error);
    }
  }
}
