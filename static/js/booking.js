// The bench's hardware rigs: the chooser's entries ("Bench 1 (booked 14:00–14:30)"), the booking
// slots of the chosen rig (book a free one, cancel yours) and the board link's figures of a session.

import { del, get, post } from "./api.js";

const $ = (id) => document.getElementById(id);
const SLOT_HOURS = 4;

/** "14:00" in the reader's clock. */
export const hhmm = (iso) => new Date(iso).toLocaleTimeString([], { hour: "2-digit", minute: "2-digit" });

/** The chooser's text for a rig: its name and the student's booking on now or next. */
export function rigLabel(rig) {
  const now = Date.now();
  const mine = rig.mine ?? [];
  const on = mine.find((b) => new Date(b.starts_at).getTime() <= now && new Date(b.ends_at).getTime() > now);
  if (on) return `${rig.name} (booked ${hhmm(on.starts_at)}–${hhmm(on.ends_at)})`;
  if (mine.length) return `${rig.name} (next: ${hhmm(mine[0].starts_at)}–${hhmm(mine[0].ends_at)})`;
  return `${rig.name} (not booked)`;
}

/** The booking that lets the student run on ``rig`` now, if any. */
export function bookedNow(rig) {
  const now = Date.now();
  return (rig?.mine ?? []).find((b) => new Date(b.starts_at).getTime() <= now && new Date(b.ends_at).getTime() > now);
}

const ms = (s) => (s === null || s === undefined ? "?" : `${(1e3 * s).toFixed(3)} ms`);

/** One line of a board link's figures, as the student reads them beside the run. */
export function linkLine(link) {
  if (!link) return "";
  const fault = link.fault ? ` — last fault: ${link.fault}` : "";
  const extra = [[link.lost_frames, "lost frames"], [link.clamps, "commands clamped to the limits"]]
    .filter(([n]) => n).map(([n, words]) => `, ${n} ${words}`).join("");
  return `Board link ${link.state}: loop jitter p50 ${ms(link.jitter_p50_s)}, p99 ${ms(link.jitter_p99_s)}; ` +
    `${link.missed_deadlines} missed deadlines${extra}${fault}`;
}

/** The rigs of the student's course, for the chooser. */
export async function loadHardware() {
  try {
    return (await get("/hardware")).data;
  } catch {
    return [];  // the simulator still works when this list cannot be read
  }
}

/** The slots card of ``rig`` (null: hide it); ``onChange`` after a booking or a cancel. */
export async function renderSlots(rig, onChange, onError) {
  const card = $("slots-card");
  if (!rig) {
    card.hidden = true;
    return;
  }
  card.hidden = false;
  $("slots-rig").textContent = rig.name;
  const slots = (await get(`/hardware/${rig.id}/slots?hours=${SLOT_HOURS}`)).data;
  const list = $("slots");
  list.replaceChildren(...slots.map((s) => {
    const li = document.createElement("li");
    li.dataset.status = s.status;
    li.dataset.start = s.starts_at;
    const label = document.createElement("span");
    const words = { free: "free", booked: "booked", yours: "yours", ended: "closed" }[s.status];
    label.textContent = `${hhmm(s.starts_at)}–${hhmm(s.ends_at)} · ${words}`;
    li.append(label);
    const button = document.createElement("button");
    button.type = "button";
    button.className = "quiet";
    if (s.status === "free") {
      button.textContent = "book";
      button.onclick = () => act(() => post(`/hardware/${rig.id}/bookings`, { starts_at: s.starts_at }));
      li.append(button);
    } else if (s.status === "yours" && s.booking) {
      button.textContent = "cancel";
      button.onclick = () => act(() => del(`/hardware/${rig.id}/bookings/${s.booking}`));
      li.append(button);
    }
    return li;
  }));

  async function act(call) {
    try {
      await call();
      await onChange();
    } catch (error) {
      onError(error);
    }
  }
}
