// The instructor's roster: the course's members, one student added by hand,
// or many from a CSV roster (username,password; a missing password is made
// up and shown once, since the server keeps only its hash), a new password
// for a student who forgot theirs, and a student taken off the course.

import { del, describe, get, post, put } from "./api.js";
import { $, el, showMessage } from "./page.js";

const NAME = /^[A-Za-z0-9_.@-]{1,64}$/;
/** Students added at once: each costs the server a password hash (most of a core for ~1 s). */
const AT_ONCE = 2;

/** Made-up passwords on the page not yet downloaded: leaving would lose them (the server keeps only hashes). */
let unsaved = 0;
window.addEventListener("beforeunload", (event) => {
  if (unsaved) event.preventDefault();
});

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
  const row = (u) => {
    const removed = Boolean(u.removed_at);
    const actions = u.role !== "student" || removed ? [] : [
      el("button", { type: "button", class: "quiet", "data-action": "password", text: "new password",
        onclick: () => newPassword(u.username) }),
      el("button", { type: "button", class: "quiet danger", "data-action": "remove", text: "remove",
        onclick: () => removeStudent(u.username, onStudents) })];
    return el("tr", { "data-user": u.username, class: removed ? "removed" : "" },
      el("td", { text: u.username }),
      el("td", { text: removed ? `${u.role}, removed ${new Date(u.removed_at).toLocaleDateString()}` : u.role }),
      el("td", {}, ...actions));
  };
  $("roster-table").replaceChildren(
    el("thead", {}, el("tr", {}, ...["User", "Role", ""].map((h) => el("th", { text: h })))),
    el("tbody", {}, ...users.map(row)));
  onStudents?.(users.filter((u) => u.role === "student" && !u.removed_at));
  return users;
}

/** A made-up password for a student who forgot theirs, shown once beside their name. */
async function newPassword(username) {
  const password = makePassword();
  try {
    await put(`/users/${encodeURIComponent(username)}/password`, { password });
  } catch (error) {
    showMessage(describe(error));
    return;
  }
  const cell = document.querySelector(`#roster-table tr[data-user="${CSS.escape(username)}"] td:last-child`);
  cell?.replaceChildren(el("span", { class: "new-password" }, "new password ", el("code", { text: password })));
  showMessage(`${username} has a new password (shown once, beside their name); their open logins have ended.`,
    "info");
}

async function removeStudent(username, onStudents) {
  if (!window.confirm(`Take ${username} off the course? They can no longer log in and leave the gradebook; ` +
    "their submissions and grades are kept.")) return;
  try {
    await del(`/users/${encodeURIComponent(username)}`);
    showMessage(`${username} is off the course; their work is kept.`, "info");
    await refreshRoster(onStudents);
  } catch (error) {
    showMessage(describe(error));
  }
}

async function importRoster(onStudents) {
  const rows = parseRoster($("roster-csv").value);
  if (!rows.length) return showMessage("The roster is empty: one student a line, username,password.");
  // Each row shows as it is done ("adding…", then its result): a class of 40 takes a while.
  const cells = rows.map(([username]) => {
    const password = el("td", {}, el("code", { text: "" }));
    const result = el("td", { text: "waiting" });
    const tr = el("tr", {}, el("td", { text: username }), password, result);
    return { tr, password, result };
  });
  $("import-result").replaceChildren(
    el("thead", {}, el("tr", {}, ...["User", "Password", "Result"].map((h) => el("th", { text: h })))),
    el("tbody", {}, ...cells.map((c) => c.tr)));
  $("import").disabled = true;
  const results = new Array(rows.length);
  let next = 0;
  let done = 0;
  const progress = () => { $("import-progress").textContent = `${done} of ${rows.length} done…`; };
  progress();
  const one = async (i) => {
    const [username, given] = rows[i];
    const password = given || makePassword();
    const cell = cells[i];
    if (!NAME.test(username)) {
      results[i] = [username, "", "not added: a user name has 1–64 letters, digits and . _ @ -"];
    } else {
      cell.result.textContent = "adding…";
      try {
        await post("/users", { username, password, role: "student" });
        results[i] = [username, given ? "(as given)" : password, "added"];
      } catch (error) {
        results[i] = [username, "", `not added: ${describe(error)}`];
      }
    }
    const [, shown, result] = results[i];
    cell.password.firstChild.textContent = shown;
    cell.result.textContent = result;
    cell.tr.className = result === "added" ? "pass" : "fail";
    if (result === "added" && shown !== "(as given)") unsaved += 1;
    done += 1;
    progress();
  };
  const worker = async () => { while (next < rows.length) await one(next++); };
  try {
    await Promise.all(Array.from({ length: Math.min(AT_ONCE, rows.length) }, worker));
  } finally {
    $("import").disabled = false;
  }
  const added = results.filter((r) => r[2] === "added").length;
  $("import-progress").textContent = `${added} of ${results.length} added.`;
  const made = results.filter((r) => r[2] === "added" && r[1] !== "(as given)");
  if (made.length) {
    const csv = `username,password\n${made.map(([u, p]) => `${u},${p}`).join("\n")}\n`;
    const link = el("a", { href: `data:text/csv;charset=utf-8,${encodeURIComponent(csv)}`,
      download: "new-passwords.csv", id: "new-passwords", text: "download the made-up passwords (CSV)" });
    link.addEventListener("click", () => { unsaved = 0; });
    $("import-result").append(el("caption", {}, link));
  }
  showMessage(`${added} of ${results.length} students added.${made.length
    ? " Made-up passwords are shown once: download or copy them now (the page asks before you leave)." : ""}`,
  added === results.length ? "info" : "error");
  await refreshRoster(onStudents);
  return undefined;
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
