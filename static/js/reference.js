// The lab sheet format (docs/lab-sheets.md, generated from the reader's model), rendered as the lab pages
// render a sheet; the instructor's editor links here beside Validate.
import { renderMarkdown } from "./markdown.js";
import { topBar } from "./page.js";

topBar();
const box = document.getElementById("reference");
const response = await fetch("/docs/lab-sheets.md");
if (response.ok) {
  await renderMarkdown(box, await response.text());
} else {
  box.textContent = `The reference could not be loaded (${response.status}).`;
}
