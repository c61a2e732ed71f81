// A lab sheet's Markdown as HTML, with marked (vendored from npm, no build
// step). A sheet is an instructor's text shown to students, so raw HTML in it
// is shown as text and a link may only go to http(s), mailto or this site.

const escapeHtml = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;",
  '"': "&quot;", "'": "&#39;" })[c]);
const SAFE_URL = /^(https?:|mailto:|\/|#|\.{0,2}\/)/i;

let marked = null;

async function renderer() {
  if (marked) return marked;
  const mod = await import("/static/vendor/marked/marked.esm.js");
  marked = new mod.Marked({ gfm: true, breaks: false });
  marked.use({
    renderer: {
      html: ({ text }) => escapeHtml(text),
      link({ href, title, tokens }) {
        const text = this.parser.parseInline(tokens);
        if (!SAFE_URL.test(href ?? "")) return text;
        return `<a href="${escapeHtml(href)}"${title ? ` title="${escapeHtml(title)}"` : ""} rel="noopener">${text}</a>`;
      },
      image: ({ text }) => escapeHtml(text ?? ""),
    },
  });
  return marked;
}

/** Render `markdown` into `container`; without the renderer the text is shown as it is. */
export async function renderMarkdown(container, markdown) {
  try {
    const md = await renderer();
    container.innerHTML = md.parse(String(markdown ?? ""));
  } catch {
    const pre = document.createElement("pre");
    pre.className = "sheet-md";
    pre.textContent = String(markdown ?? "");
    container.replaceChildren(pre);
  }
}
