// The instructor's sheet editor: one interface (text, setText, mark the
// validator's problems at their lines, go to a line), two backends. CodeMirror
// (cmeditor.js) when the server has it installed; else the page's own
// textarea with its numbered gutter, and a note that says why, as the bench
// says so when uPlot is missing.

import { $, el } from "./page.js";

/** The textarea and the gutter beside it (instructor.html's markup): the textarea is as tall as its text, so both
 * scroll as one. Long lines do not wrap here: a wrapped line would put the gutter's numbers out of step. */
function textareaEditor() {
  const area = $("source");
  let marked = [];

  function render() {
    const bad = new Map(marked.map((i) => [i.line, i]));
    const n = area.value.split("\n").length;
    $("gutter").replaceChildren(...Array.from({ length: n }, (_, k) => {
      const issue = bad.get(k + 1);
      const span = el("span", { class: issue ? "err" : undefined, title: issue ? `${issue.field}: ${issue.message}` : undefined,
        "data-line": String(k + 1), text: String(k + 1) });
      return el("div", {}, span);
    }));
    area.style.height = "auto";
    area.style.height = `${area.scrollHeight}px`;
  }

  area.addEventListener("input", render);
  return {
    kind: "textarea",
    text: () => area.value,
    setText(source) {
      area.value = source;
      marked = [];
      render();
    },
    mark(list) {
      marked = list.filter((i) => i.line);
      render();
    },
    goTo(n) {
      const lines = area.value.split("\n");
      const start = lines.slice(0, n - 1).reduce((a, l) => a + l.length + 1, 0);
      area.focus();
      area.setSelectionRange(start, start + (lines[n - 1]?.length ?? 0));
      const lineH = parseFloat(getComputedStyle(area).lineHeight) || 17;
      $("editor").scrollTop = Math.max(0, (n - 4) * lineH);
    },
  };
}

/** Why CodeMirror did not load: the server's 503 says what to run; any other failure is named as it is. */
async function whyMissing(error) {
  try {
    const r = await fetch("/static/vendor/esm/@codemirror/view.js", { method: "GET" });
    if (!r.ok) return (await r.json()).error?.message ?? `HTTP ${r.status}`;
  } catch { /* the server is gone too: say what the import said */ }
  return String(error?.message ?? error);
}

/** The editor in instructor.html's #editor, holding `text`. An edit leaves the problems marked (CodeMirror moves
 * each mark with its line) until the next Validate replaces them. */
export async function sheetEditor(text) {
  try {
    const { codeMirrorEditor } = await import("./cmeditor.js");
    const box = $("editor");
    box.replaceChildren();
    box.classList.add("cm");
    return codeMirrorEditor(box, text);
  } catch (error) {
    const note = $("editor-note");
    note.textContent = `Plain-text editor (no highlighting or wrapping): ${await whyMissing(error)}`;
    note.hidden = false;
    const editor = textareaEditor();
    editor.setText(text);
    return editor;
  }
}
