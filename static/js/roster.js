// The instructor's roster: the course's members, one student added by hand,
// or many from a CSV roster (username,password; a missing password is made
// up and shown once, since the server keeps only its hash).

import { describe, get, post } from "./api.js";
import { $, el, showMessage } from "./page.js";

const NAME = /^[A-Za-z0-9_.@-]{1,64}$/;

/** A password of 12 characters from the browser's cryptographic generator. */
function makePassword() {
  const alphabet = "abcdefghijkmnopqrstuvwxyzABCDEFGHJKLMNPQRSTUVWXYZ23456789";
  const bytes = crypto.getRandomValues(new Uint8Array(12));
  return [...bytes].map((b) => alphabet[b % alphabet.length]).join("");
}

/** The roster's rows: [username, password|""]; a header line ("username,…") and blank lines are skipped. */
export function parseRoster(text) {
  const rows = [];
  for (const raw of String(text).split(/\r?\n/)) {
    const line = raw.trim();
    if (!line) continue;
    const cells = line.split(/[,;\t]/).map((c) => c.trim().replace(/^"(.*)"$/, "$1"));
    if (rows.length === 0 && /^(user(name)?|login|name)$/i.test(cells[0])) continue;
    rows.push([cells[0], cells[1] ?? ""]);
  }
  return rows;
}

export async function refreshRoster(onStudents) {
  const users = (await get("/users")).data;
  $("roster-table").replaceChildren(el("thead", {}, el("tr", {}, el("th", { text: "User" }), el("th", { text: "Role" }))),
    el("tbody", {}, ...users.map((u) => el("tr", { "data-user": u.username }, el("td", { text: u.username }), el("td", { text: u.role })))));
  onStudents?.(users.filter((u) => u.role === "student"));
  return users;
}

async function importRoster(onStudents) {
  const rows = parseRoster($("roster-csv").value);
  if (!rows.length) return showMessage("The roster is empty: one student a line, username,password.");
  const results = [];
  for (const [username, given] of rows) {
    const password = given || makePassword();
    if (!NAME.test(username)) {
      results.push([username, "", "not added: a user name has 1–64 letters, digits and . _ @ -"]);
      continue;
    }
    try {
      await post("/users", { username, password, role: "student" });
      results.push([username, given ? "(as given)" : password, "added"]);
    } catch (error) {
      results.push([username, "", `not added: ${describe(error)}`]);
    }
  }
  const added = results.filter((r) => r[2] === "added").length;
  $("import-result").replaceChildren(
    el("thead", {}, el("tr", {}, ...["User", "Password", "Result"].map((h) => el("th", { text: h })))),
    el("tbody", {}, ...results.map(([u, p, r]) => el("tr", { class: r === "added" ? "pass" : "fail" },
      el("td", { text: u }), el("td", {}, el("code", { text: p })), el("td", { text: r })))));
  const made = results.filter((r) => r[2] === "added" && r[1] !== "(as given)");
  if (made.length) {
    const csv = `username,password\n${made.map(([u, p]) => `${u},${p}`).join("\n")}\n`;
    $("import-result").append(el("caption", {}, el("a", { href: `data:text/csv;charset=utf-8,${encodeURIComponent(csv)}`,
      download: "new-passwords.csv", id: "new-passwords", text: "download the made-up passwords (CSV)" })));
  }
  showMessage(`${added} of ${results.length} students added.${results.some((r) => r[1] && r[1] !== "(as given)")
    ? " Made-up passwords are shown once: copy them now." : ""}`, added === results.length ? "info" : "error");
  await refreshRoster(onStudents);
}

export function initRoster(user, onStudents) {
  $("roster-course").textContent = user.course ?? "your course";
  $("add-student").addEventListener("submit", async (event) => {
    event.preventDefault();
    try {
      const u = await post("/users", { username: $("new-username").value.trim(), password: $("new-password").value, role: "student" });
      showMessage(`Added ${u.username} to ${u.course ?? "the course"}.`, "info");
      $("new-username").value = $("new-password").value = "";
      await refreshRoster(onStudents);
    } catch (error) {
      showMessage(describe(error));
    }
  });
  $("roster-file").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    if (file) $("roster-csv").value = await file.text();
  });
  $("import").addEventListener("click", () => importRoster(onStudents).catch((e) => showMessage(describe(e))));
}
