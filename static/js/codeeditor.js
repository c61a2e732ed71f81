// A controller's source: a plain textarea with line numbers beside it (the
// gutter scrolls with the text), Tab indenting by four spaces, and a line
// marked when the server names it (a syntax error's, the traceback's last).
// No editor library: a controller is tens of lines.

import { el } from "./page.js";

/** The skeleton a student starts from: the interface, with what reset() receives and what step() reads. */
export function controllerTemplate(params = ["sample_period_s", "u_min_v", "u_max_v"]) {
  return [
    "class Controller:",
    "    def reset(self, params):",
    `        # params: ${params.join(", ")}`,
    '        self.dt = params["sample_period_s"]',
    "        self.integral = 0.0",
    "",
    "    def step(self, t, m):",
    "        # m: reference, angle_rad, tach_rad_s, velocity_rad_s, force_n (the sensors, never the true state)",
    "        e = m.reference - m.velocity_rad_s",
    "        self.integral += e * self.dt",
    "        return 1.0 * e + 1.0 * self.integral",
    "",
  ].join("\n");
}

/** A code editor in `box`; returns {textarea, value(), set(text), markLine(n | null)}. */
export function codeEditor(box, { id, value = "", label = "Your controller (Python)" } = {}) {
  const gutter = el("pre", { class: "code-gutter", "aria-hidden": "true" });
  const area = el("textarea", { id, class: "code-text", spellcheck: "false", autocomplete: "off",
    autocapitalize: "off", wrap: "off", rows: "16", "aria-label": label });
  area.value = value;
  let marked = null;
  const number = () => {
    const n = area.value.split("\n").length;
    gutter.replaceChildren(...Array.from({ length: n }, (_, i) =>
      el("span", { class: i + 1 === marked ? "bad" : "", text: `${i + 1}\n` })));
    gutter.scrollTop = area.scrollTop;
  };
  area.addEventListener("input", number);
  area.addEventListener("scroll", () => { gutter.scrollTop = area.scrollTop; });
  area.addEventListener("keydown", (e) => {
    if (e.key !== "Tab" || e.shiftKey) return;
    e.preventDefault();
    area.setRangeText("    ", area.selectionStart, area.selectionEnd, "end");
    number();
  });
  box.append(el("div", { class: "code-editor" }, gutter, area));
  number();
  return {
    textarea: area,
    value: () => area.value,
    set: (text) => { area.value = text; number(); },
    markLine: (line) => { marked = line || null; number(); },
  };
}

/** What a fault and the code's output say, as a block under a run or a grade (nothing if neither). */
export function faultBlock(fault, output) {
  const parts = [];
  if (fault) {
    parts.push(el("p", { class: "code-fault", text: fault.message }));
    if (fault.traceback?.length) parts.push(el("pre", { class: "code-trace", text: fault.traceback.join("\n") }));
  }
  if (output) {
    parts.push(el("details", { class: "code-output", open: true },
      el("summary", { text: "Your code printed" }), el("pre", { text: output })));
  }
  return parts.length ? el("div", { class: "code-report" }, ...parts) : null;
}
