// The labs published to the student's course: each with its rig, deadline
// and tasks, linking to the sheet beside the student's rig.

import { describe, get } from "./api.js";
import { $, el, renderNav, renderWho, requireLogin, showMessage, topBar, when } from "./page.js";
import { deadlineOf } from "./sheetview.js";

async function start() {
  topBar();
  const user = await requireLogin($("labs"));
  renderNav(user);
  renderWho(user);
  const [labs, rigs] = (await Promise.all([get("/labs"), get("/rigs")])).map((answer) => answer.data);
  const rigName = Object.fromEntries(rigs.map((r) => [r.rig, r.name]));
  $("labs-title").textContent = user.course ? `Labs of ${user.course}` : "Labs";
  $("labs-hint").textContent = labs.length ? "Open a lab to work it on your own rig beside its sheet."
    : "No lab is published to your course yet.";
  if (user.role === "instructor") {
    $("labs-hint").append(" ", el("a", { href: "/instructor", text: "Manage labs on the instructor page." }));
  }
  $("lab-list").replaceChildren(...labs.map((lab) => {
    const deadline = deadlineOf(lab, user.course);
    const tasks = lab.tasks?.length;
    return el("li", { class: "card lab-item", "data-lab": lab.id },
      el("a", { href: `/labs/${encodeURIComponent(lab.id)}`, class: "lab-link", text: lab.title }),
      el("span", { class: "meta", text: [rigName[lab.rig] ?? lab.rig, tasks ? `${tasks} tasks` : null,
        deadline ? `due ${when(deadline)}` : "no deadline"].filter(Boolean).join(" · ") }));
  }));
  window.__labs = { labs, ready: true };
}

start().catch((error) => showMessage(describe(error)));
