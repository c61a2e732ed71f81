// The lab sheet format (docs/lab-sheets.md, generated from the reader's model), rendered as the lab pages
// render a sheet; the instructor's editor links here beside Validate.
import { renderMarkdown } from "./markdown.js";
import { topBar } from "./page.js";

topBar();
const box = document.getElementById("reference");
const response = await fetch("/docs/lab-sheets.md");
if (response.ok) {
  await renderMarkdown(box, await response.text());
  // The reference links to its own headings as GitHub names them (`[scenario](#scenario)`, `#task-audit`).
  for (const h of box.querySelectorAll("h1, h2, h3")) {
    h.id = h.textContent.trim().toLowerCase().replace(/[^\w\- ]/g, "").replace(/ /g, "-");
  }
  if (location.hash) document.getElementById(location.hash.slice(1))?.scrollIntoView();
} else {
  box.textContent = `The reference could not be loaded (${response.status}).`;
}
