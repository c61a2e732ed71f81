// The sheet editor on CodeMirror 6: YAML front matter and Markdown highlighted,
// long lines wrapped, and the validator's problems marked in a gutter of their
// own beside the line numbers. Its packages are bare imports that the
// instructor page's import map resolves (app/pages.py ESM); sheeteditor.js
// loads this module and falls back to the textarea if they are missing.

import { EditorState, RangeSet, StateEffect, StateField } from "@codemirror/state";
import {
  Decoration, EditorView, GutterMarker, drawSelection, gutter, highlightActiveLine, keymap, lineNumbers,
} from "@codemirror/view";
import { defaultKeymap, history, historyKeymap, indentWithTab } from "@codemirror/commands";
import { bracketMatching, defaultHighlightStyle, indentOnInput, syntaxHighlighting } from "@codemirror/language";
import { markdown } from "@codemirror/lang-markdown";
import { yamlFrontmatter } from "@codemirror/lang-yaml";

class IssueMarker extends GutterMarker {
  constructor(issue) {
    super();
    this.issue = issue;
  }

  eq(other) {
    return other.issue === this.issue;
  }

  toDOM() {
    const span = document.createElement("span");
    span.className = "err";
    span.textContent = "!";
    span.title = `${this.issue.field ? `${this.issue.field}: ` : ""}${this.issue.message}`;
    return span;
  }
}

const setIssues = StateEffect.define();
const issueLine = Decoration.line({ class: "cm-issue-line" });

// The marks follow their lines while the instructor edits above them, until the next Validate replaces them.
const issues = StateField.define({
  create: () => ({ markers: RangeSet.empty, lines: Decoration.none }),
  update(value, tr) {
    for (const effect of tr.effects) {
      if (!effect.is(setIssues)) continue;
      const doc = tr.state.doc;
      // One mark a line (the first problem's title; the list below the editor has them all), in line order.
      const byLine = new Map();
      for (const issue of effect.value) {
        const n = Math.min(Math.max(1, issue.line), doc.lines);
        if (!byLine.has(n)) byLine.set(n, issue);
      }
      const lines = [...byLine.keys()].sort((a, b) => a - b);
      return {
        markers: RangeSet.of(lines.map((n) => new IssueMarker(byLine.get(n)).range(doc.line(n).from))),
        lines: Decoration.set(lines.map((n) => issueLine.range(doc.line(n).from))),
      };
    }
    return tr.docChanged ? { markers: value.markers.map(tr.changes), lines: value.lines.map(tr.changes) } : value;
  },
  provide: (field) => EditorView.decorations.from(field, (value) => value.lines),
});

const theme = EditorView.theme({
  "&": { fontSize: "12px", maxHeight: "460px", backgroundColor: "#fff" },
  ".cm-scroller": { fontFamily: "ui-monospace, monospace", lineHeight: "1.45", overflow: "auto" },
  ".cm-content": { minHeight: "300px" },
  ".cm-gutters": { backgroundColor: "#f4f5f7", color: "var(--muted)", borderRight: "1px solid var(--line)" },
  ".cm-issues .cm-gutterElement": { padding: "0 2px 0 4px" },
  ".cm-issues .err": { display: "inline-block", width: "1.2em", textAlign: "center", color: "#fff",
    backgroundColor: "var(--bad)", borderRadius: "2px", fontWeight: "700", cursor: "help" },
  ".cm-issue-line": { backgroundColor: "var(--bad-bg, #fdecec)" },
  "&.cm-focused": { outline: "none" },
});

/** A CodeMirror editor in `box` (its textarea and gutter replaced), with the same interface as the textarea's. */
export function codeMirrorEditor(box, text) {
  const view = new EditorView({
    parent: box,
    state: EditorState.create({
      doc: text,
      extensions: [
        issues,
        gutter({ class: "cm-issues", markers: (v) => v.state.field(issues).markers }),
        lineNumbers(),
        history(),
        drawSelection(),
        indentOnInput(),
        bracketMatching(),
        highlightActiveLine(),
        syntaxHighlighting(defaultHighlightStyle, { fallback: true }),
        yamlFrontmatter({ content: markdown() }),
        EditorView.lineWrapping,
        EditorView.contentAttributes.of({ "aria-label": "Sheet source (Markdown with YAML front matter)",
          spellcheck: "false" }),
        keymap.of([...defaultKeymap, ...historyKeymap, indentWithTab]),
        theme,
      ],
    }),
  });
  return {
    kind: "codemirror",
    view,
    text: () => view.state.doc.toString(),
    setText(source) {
      view.dispatch({ changes: { from: 0, to: view.state.doc.length, insert: source }, effects: setIssues.of([]) });
    },
    mark(list) {
      view.dispatch({ effects: setIssues.of(list.filter((i) => i.line)) });
    },
    goTo(n) {
      const line = view.state.doc.line(Math.min(Math.max(1, n), view.state.doc.lines));
      view.dispatch({ selection: { anchor: line.from, head: line.to }, scrollIntoView: true });
      view.focus();
    },
  };
}
