// What every page shares: the top bar with the one message strip under it,
// the login card, the top bar's links (an instructor is offered the
// instructor page, a student the lab list) and a tiny DOM helper.

import { describe, get, logIn, post } from "./api.js";

// How long a message stays unless dismissed: news briefly, a problem long enough to read.
const MESSAGE_MS = { info: 5000, error: 15000 };

export const $ = (id) => document.getElementById(id);

/** `el("td", {class: "x", text: "…"}, child, …)`: text is set as text, never parsed as HTML. */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? "" : v);
  }
  node.append(...children.filter((c) => c !== null && c !== undefined));
  return node;
}

/**
 * The top bar of every page, built here rather than typed in each: a page has an empty
 * `<header class="topbar">` (the bench puts its session picker in it) and this fills it in around what the
 * page put there — the name, the links (renderNav), then the user with a logout (renderWho) — with the
 * one place for messages under it, in the page's flow, so that a message never covers a chart.
 */
export function topBar(header = document.querySelector("header.topbar")) {
  header.prepend(el("h1", { text: "DynoLab" }), el("nav", { class: "nav", id: "nav", hidden: true }));
  header.append(el("div", { class: "who", id: "who", hidden: true }, el("span", { id: "who-name" }),
    el("button", { type: "button", id: "logout", class: "quiet", text: "Log out" })));
  header.after(el("div", { id: "messages", class: "messages", role: "status", "aria-live": "polite" }));
}

/** One message at a time, in one place under the top bar; each can be dismissed and goes by itself. */
export function showMessage(text, kind = "error") {
  const box = el("div", { class: `message ${kind === "info" ? "info" : ""}`, role: kind === "info" ? "status" : "alert" },
    el("span", { text }), el("button", { type: "button", text: "×", "aria-label": "Dismiss", onclick: () => box.remove() }));
  $("messages").replaceChildren(box);
  setTimeout(() => box.remove(), MESSAGE_MS[kind] ?? MESSAGE_MS.error);
}

/**
 * The server lost (`up` false): a banner that stays until it answers again, over everything, saying
 * what is paused; back (`up` true): the banner goes, and `back` says what resumed.
 */
export function connectionBanner(up, back = "Connected to the server again: the plots and the rig's status resume.") {
  let banner = document.getElementById("outage");
  if (!up) {
    if (banner) return;
    banner = el("div", { id: "outage", class: "outage", role: "alert" },
      el("span", { text: `No connection to the server since ${new Date().toLocaleTimeString()}: the plots ` +
        "and the rig's status shown are not live. Trying again…" }));
    document.body.prepend(banner);
    return;
  }
  if (!banner) return;
  banner.remove();
  showMessage(back, "info");
}

export function clearMessages() {
  $("messages").replaceChildren();
}

/** The top bar's links for this user: the pages their role uses, the current one marked. */
export function renderNav(user, nav = $("nav")) {
  if (!nav) return;
  const links = [["/", "Bench"], ["/labs", "Labs"]];
  if (user.role === "instructor") links.push(["/instructor", "Instructor page"]);
  nav.replaceChildren(...links.map(([href, text]) => {
    const here = href === "/" ? location.pathname === "/" : location.pathname.startsWith(href);
    return el("a", { href, text, class: here ? "here" : undefined, "aria-current": here ? "page" : undefined });
  }));
  nav.hidden = false;
}

/** The top bar's "who" with its logout. */
export function renderWho(user, onLogout) {
  $("who-name").textContent = `${user.username} (${user.role}${user.course ? `, ${user.course}` : ""})`;
  $("who").hidden = false;
  $("logout").onclick = async () => {
    try {
      await post("/auth/logout");
    } finally {
      onLogout?.();
      location.reload();
    }
  };
}

/**
 * The logged-in user, or — after a login card the user fills in — the one who logs in. `main` is the
 * page's content, hidden while the card shows.
 */
export async function requireLogin(main) {
  try {
    return await get("/auth/me");
  } catch (error) {
    if (error.status !== 401) throw error;
  }
  main.hidden = true;
  const form = el("form", { class: "card", id: "login-form" },
    el("h2", { text: "Log in to the lab" }),
    el("label", {}, "User name ", el("input", { name: "username", autocomplete: "username", required: true })),
    el("label", {}, "Password ", el("input", { name: "password", type: "password", autocomplete: "current-password",
      required: true })),
    el("button", { type: "submit", text: "Log in" }));
  const card = el("main", { class: "login", id: "login-view" }, form);
  main.before(card);
  return new Promise((resolve) => {
    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      const data = new FormData(form);
      try {
        await logIn(data.get("username"), data.get("password"),
          (s) => showMessage(`Many students are logging in; trying again in ${Math.ceil(s)} s…`, "info"));
        clearMessages();
        card.remove();
        main.hidden = false;
        resolve(await get("/auth/me"));
      } catch (error) {
        showMessage(error.status === 401 ? "Wrong user name or password." : describe(error));
      }
    });
  });
}

/** Run `action`, showing any failure as a message; returns its result or undefined. */
export async function guarded(action) {
  try {
    return await action();
  } catch (error) {
    showMessage(describe(error));
    return undefined;
  }
}

/**
 * A date and time as the reader's clock shows it; a time to come also says how far off it is. A past
 * time says no "(1 s ago)": the text is not redrawn, and a count of seconds left on screen goes stale.
 */
export function when(iso) {
  if (!iso) return "—";
  const date = new Date(iso);
  const s = (date.getTime() - Date.now()) / 1000;
  if (s < 60) return date.toLocaleString();
  const span = s < 5400 ? `${Math.round(s / 60)} min` : s < 172800 ? `${Math.round(s / 3600)} h`
    : `${Math.round(s / 86400)} days`;
  return `${date.toLocaleString()} (in ${span})`;
}
